.DELETE_ON_ERROR:

VENV := .venv
SINGLE_THREAD := OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1

.PHONY: test campaign

$(VENV)/.installed: pyproject.toml
	python3 -m venv $(VENV)
	$(VENV)/bin/python -m pip install --upgrade pip
	$(VENV)/bin/python -m pip install -e '.[test]'
	touch $@

test: $(VENV)/.installed
	$(SINGLE_THREAD) $(VENV)/bin/python -m pytest -q tests

# --- campaign ------------------------------------------------------------------------------
# Runs the stages of a small campaign. CAMPAIGN_STAGES is a placeholder for the campaign author;
# for now it only checks that the pkmctl command line starts.
CAMPAIGN_STAGES := $(VENV)/bin/pkmctl --help

campaign: $(VENV)/.installed
	$(SINGLE_THREAD) $(CAMPAIGN_STAGES)
# --- end of campaign -----------------------------------------------------------------------
