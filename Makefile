.DELETE_ON_ERROR:

VENV := .venv
SINGLE_THREAD := OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1

.PHONY: test campaign clean-campaign schema

$(VENV)/.installed: pyproject.toml
	python3 -m venv $(VENV)
	$(VENV)/bin/python -m pip install --upgrade pip
	$(VENV)/bin/python -m pip install -e '.[test]'
	touch $@

schema: $(VENV)/.installed
	$(VENV)/bin/pkmctl schema configs/schema

test: $(VENV)/.installed
	$(SINGLE_THREAD) $(VENV)/bin/python -m pytest -q tests

# --- campaign ------------------------------------------------------------------------------
# Every artefact is a target with its real inputs: a changed config reruns only what depends on
# it; .DELETE_ON_ERROR removes a target whose command failed (pkmctl itself never leaves half a file).
PKMCTL := $(SINGLE_THREAD) $(VENV)/bin/pkmctl
C := configs/campaign
OUT := campaign
MACHINE := configs/machines/palida.yaml
TRAJECTORIES := circle square validation_circle excitation_optimal
TRAJ_FILES := $(TRAJECTORIES:%=$(OUT)/%.h5)
SIM_FILES := $(TRAJECTORIES:%=$(OUT)/%_pd.h5)

PARAMETERS := $(OUT)/parameters.h5
TRACKING := $(OUT)/tracking.h5
ILC_RUNS := $(OUT)/ilc_circle_pl.h5 $(OUT)/ilc_circle_cm.h5

campaign: $(TRAJ_FILES) $(SIM_FILES) $(PARAMETERS) $(TRACKING) $(ILC_RUNS)
	@echo "campaign artefacts in $(OUT)/:"; for f in $^; do echo "  $$f"; done
	@echo "identified parameters: $(OUT)/parameters.csv; validation: $(OUT)/parameters_validation.csv"
	@echo "tracking with and without feedforward: $(OUT)/tracking.csv"
	@echo "learning control, e_RMS per trial: $(OUT)/ilc_circle_pl.csv, $(OUT)/ilc_circle_cm.csv"
	@echo "inspect any artefact with: $(VENV)/bin/pkmctl inspect $(OUT)/parameters.h5"

$(OUT)/.exists:
	mkdir -p $(OUT) && touch $@

$(TRAJ_FILES): $(OUT)/%.h5: $(C)/%.yaml $(MACHINE) | $(VENV)/.installed $(OUT)/.exists
	$(PKMCTL) design-trajectory $< -o $@ --quiet

$(SIM_FILES): $(OUT)/%_pd.h5: $(C)/simulate_%_pd.yaml $(OUT)/%.h5 $(MACHINE) | $(VENV)/.installed $(OUT)/.exists
	$(PKMCTL) simulate $< -t $(OUT)/$*.h5 -o $@ --quiet

$(PARAMETERS): $(C)/identify.yaml $(OUT)/excitation_optimal_pd.h5 $(OUT)/excitation_optimal.h5 $(OUT)/validation_circle_pd.h5 \
		$(OUT)/validation_circle.h5 $(MACHINE) | $(VENV)/.installed
	$(PKMCTL) identify $< -o $@ --quiet

$(TRACKING): $(C)/evaluate_feedforward.yaml $(PARAMETERS) $(OUT)/validation_circle.h5 $(MACHINE) | $(VENV)/.installed
	$(PKMCTL) evaluate-feedforward $< -o $@ --quiet

$(ILC_RUNS): $(OUT)/ilc_%.h5: $(C)/ilc_%.yaml $(OUT)/circle.h5 $(MACHINE) | $(VENV)/.installed
	$(PKMCTL) ilc-run $< -o $@ --quiet

clean-campaign:
	rm -rf $(OUT)
