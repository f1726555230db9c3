VENV := .venv
SINGLE_THREAD := OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1

.PHONY: test schema golden

$(VENV)/.installed: pyproject.toml
	python3 -m venv $(VENV)
	$(VENV)/bin/python -m pip install --upgrade pip
	$(VENV)/bin/python -m pip install -e '.[test]'
	touch $@

schema: $(VENV)/.installed
	$(VENV)/bin/pkmctl schema configs/schema

# Two workers (pytest-xdist), one per core; each test file stays on one worker, so its module
# fixtures (a small campaign, a corpus of artefacts) are made once; the files go out in the order
# of tests/conftest.py (SLOWEST_FIRST), not xdist's by number of tests.
test: $(VENV)/.installed
	$(SINGLE_THREAD) $(VENV)/bin/python -m pytest -q -n 2 --dist loadfile --no-loadscope-reorder tests

# --- campaign: the rules are in configs/campaign.mk (also what `pkmctl init` gives a new campaign)
PKMCTL := $(SINGLE_THREAD) $(VENV)/bin/pkmctl
SETUP := $(VENV)/.installed
CONFIGS := configs
include configs/campaign.mk

# --- golden files: the small campaign of data/golden, rebuilt from scratch (after an intended change
# of results; tests/test_golden.py compares a rerun with them)
golden: $(VENV)/.installed
	rm -rf data/golden/campaign
	$(MAKE) -C data/golden campaign PKMCTL="$(SINGLE_THREAD) $(CURDIR)/$(VENV)/bin/pkmctl"
