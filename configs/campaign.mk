# The campaign's rules: every artefact is a target with its real inputs, so a changed config reruns
# only what depends on it, `make -j2` is safe, and .DELETE_ON_ERROR removes a target whose command
# failed (pkmctl itself never leaves half a file). Included by a Makefile that sets
#   PKMCTL   the pkmctl command          SETUP  an order-only prerequisite that installs it (or empty)
#   CONFIGS  the configs folder (machines/, campaign/, studies/)
# and may set MACHINE, EXCITATION (the identification's excitation trajectory), TRAJECTORIES,
# CIRCLE_STUDIES and SQUARE_STUDIES (data/golden/Makefile runs a small campaign so).
# Outputs go to campaign/ beside CONFIGS: the configs name their inputs as ../../campaign/...
.DELETE_ON_ERROR:

# Every core by default (JOBS=1 for one at a time). Each stage prints one line: what it made, its
# headline figure and its time (QUIET=--quiet for none); no progress bars, which parallel stages
# would draw over each other.
# (nproc without OMP_NUM_THREADS, which it would obey: pkmctl runs single-threaded, make need not)
JOBS ?= $(shell env -u OMP_NUM_THREADS -u OMP_THREAD_LIMIT nproc 2>/dev/null || sysctl -n hw.ncpu 2>/dev/null || echo 1)
ifeq ($(CAMPAIGN_SERVED),)  # (the make inside `pkmctl serve`, below, shares its parent's jobs)
MAKEFLAGS += -j$(JOBS)
endif
QUIET ?=
RUN = @PKMCTL_PROGRESS=0 $(PKMCTL)

C := $(CONFIGS)/campaign
S := $(CONFIGS)/studies
OUT := campaign
MACHINE ?= $(CONFIGS)/machines/palida.yaml
EXCITATION ?= excitation_optimal

TRAJECTORIES ?= circle square validation_circle $(EXCITATION)
TRAJ_FILES := $(TRAJECTORIES:%=$(OUT)/%.h5)
SIM_FILES := $(OUT)/validation_circle_pd.h5 $(OUT)/$(EXCITATION)_pd.h5
PARAMETERS := $(OUT)/parameters.h5
TRACKING := $(OUT)/tracking.h5

# the learning studies of the report (configs/studies/): both laws on both tasks in the loops where
# their designs pass the coupled-convergence gate, the noise study, the 200-trial runs, and the
# paper's per-strut designs where they pass it (under computed force; under PD the gate refuses them)
LAWS := pl cm
# (the 200-trial runs first: with every core busy, the longest jobs should not be the last to start)
CIRCLE_STUDIES ?= $(LAWS:%=long_circle_%) long_circle_pl_qfilter \
	$(foreach law,$(LAWS),circle_$(law)_decentralised circle_$(law)_decentralised_ff \
	circle_$(law)_centralised) $(foreach level,0 0p5 1 2 4,$(LAWS:%=noise_$(level)_circle_%)) \
	$(LAWS:%=circle_%_paper_per_strut_cf)
# the square's response is measured around the circle in the loops with feedforward (its dwells at
# rest spoil a measurement around it: docs/ilc-studies.md)
SQUARE_STUDIES ?= $(LAWS:%=square_%_decentralised) $(LAWS:%=square_%_decentralised_ff_circle_frf) \
	square_cm_centralised_circle_frf square_pl_centralised_circle_frf
STUDY_FILES := $(CIRCLE_STUDIES:%=$(OUT)/studies/%.h5) $(SQUARE_STUDIES:%=$(OUT)/studies/%.h5)
REPORT := $(OUT)/report/report.html

# Every pkmctl command of the campaign forks from one warm command server (`pkmctl serve`,
# docs/architecture.md) instead of importing pkmctl and loading its compiled kernels again: this
# make starts one and runs itself again inside it, with the same makefile and variables. Only for
# `make campaign` alone (another goal beside it would be made by both makes at once), not for a
# dry run (`make -n` runs no command) and not inside a server already.
DRY_RUN := $(findstring n,$(firstword -$(MAKEFLAGS)))
ifeq ($(PKMCTL_SERVER)$(DRY_RUN)$(filter-out campaign,$(or $(MAKECMDGOALS),campaign)),)
campaign: | $(SETUP)
	@$(PKMCTL) serve -- $(MAKE) --no-print-directory -f $(firstword $(MAKEFILE_LIST)) campaign CAMPAIGN_SERVED=yes
else
campaign: $(REPORT)
	@echo "campaign artefacts in $(OUT)/ (inspect any with: pkmctl inspect FILE)"
	@echo "identified parameters: $(OUT)/parameters.csv; tracking: $(OUT)/tracking.csv"
	@echo "report: $(REPORT) and $(OUT)/report/report.pdf (figures as PNG and PDF in $(OUT)/report/figures/)"
endif

$(OUT)/.exists:
	mkdir -p $(OUT) && touch $@

$(OUT)/studies/.exists: | $(OUT)/.exists
	mkdir -p $(OUT)/studies && touch $@

$(TRAJ_FILES): $(OUT)/%.h5: $(C)/%.yaml $(MACHINE) | $(SETUP) $(OUT)/.exists
	$(RUN) design-trajectory $< -o $@ $(QUIET)

$(SIM_FILES): $(OUT)/%_pd.h5: $(C)/simulate_%_pd.yaml $(OUT)/%.h5 $(MACHINE) | $(SETUP) $(OUT)/.exists
	$(RUN) simulate $< -t $(OUT)/$*.h5 -o $@ $(QUIET)

$(PARAMETERS): $(C)/identify.yaml $(OUT)/$(EXCITATION)_pd.h5 $(OUT)/$(EXCITATION).h5 \
		$(OUT)/validation_circle_pd.h5 $(OUT)/validation_circle.h5 $(MACHINE) | $(SETUP)
	$(RUN) identify $< -o $@ $(QUIET)

$(TRACKING): $(C)/evaluate_feedforward.yaml $(PARAMETERS) $(OUT)/validation_circle.h5 $(MACHINE) | $(SETUP)
	$(RUN) evaluate-feedforward $< -o $@ $(QUIET)

$(CIRCLE_STUDIES:%=$(OUT)/studies/%.h5): $(OUT)/studies/%.h5: $(S)/%.yaml $(OUT)/circle.h5 $(MACHINE) \
		| $(SETUP) $(OUT)/studies/.exists
	$(RUN) ilc-run $< -o $@ $(QUIET)

$(SQUARE_STUDIES:%=$(OUT)/studies/%.h5): $(OUT)/studies/%.h5: $(S)/%.yaml $(OUT)/square.h5 $(OUT)/circle.h5 $(MACHINE) \
		| $(SETUP) $(OUT)/studies/.exists
	$(RUN) ilc-run $< -o $@ $(QUIET)

# (the identification chain first: it is a sequence of stages, the studies fill the other cores)
$(REPORT): $(C)/report.yaml $(TRACKING) $(PARAMETERS) $(OUT)/$(EXCITATION)_pd.h5 $(OUT)/$(EXCITATION).h5 \
		$(STUDY_FILES) $(MACHINE) | $(SETUP)
	$(RUN) report $< -o $(OUT)/report $(QUIET)

clean-campaign:
	rm -rf $(OUT)

.PHONY: campaign clean-campaign

# --- sweeps (configs/sweeps/, `make sweeps`; not part of `make campaign`): many runs on Dask, a
# local cluster on this machine's cores unless DASK_SCHEDULER_ADDRESS names a running scheduler
# (docs/sweeps.md). An interrupted sweep keeps its finished points; `make sweeps` again resumes it.
W := $(CONFIGS)/sweeps
SWEEP_TABLES := $(OUT)/sweeps/identification_monte_carlo/table.csv $(OUT)/sweeps/learning_gain_noise/table.csv

sweeps: $(SWEEP_TABLES)
	@echo "sweep tables: $(SWEEP_TABLES)"

$(OUT)/sweeps/.exists: | $(OUT)/.exists
	mkdir -p $(OUT)/sweeps && touch $@

$(OUT)/sweeps/identification_monte_carlo/table.csv: $(W)/identification_monte_carlo.yaml \
		$(C)/simulate_excitation_optimal_pd.yaml $(C)/identify.yaml $(OUT)/excitation_optimal.h5 $(MACHINE) \
		| $(SETUP) $(OUT)/sweeps/.exists
	$(RUN) sweep $< -o $(@D) $(QUIET)

$(OUT)/sweeps/learning_gain_noise/table.csv: $(W)/learning_gain_noise.yaml $(S)/noise_1_circle_pl.yaml \
		$(OUT)/circle.h5 $(MACHINE) | $(SETUP) $(OUT)/sweeps/.exists
	$(RUN) sweep $< -o $(@D) $(QUIET)

.PHONY: sweeps
