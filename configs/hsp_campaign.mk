# The HSP campaign's rules (docs/hsp.md, The HSP campaign), what `pkmctl init DIR --machine hsp`
# gives a new campaign as configs/campaign.mk: actuator identification (the multisine run and the
# blocked-piston test), the mechanism's identification, the tracking of the standard regime and the
# demanding road profile (hsp/road_demanding.yaml) per controller variant, the learning runs
# (drive-file iteration and the paper's two laws on both tasks) and the report. Every artefact is a target with its real inputs, as in PaLiDA's
# campaign.mk. Included by a Makefile that sets
#   PKMCTL   the pkmctl command          SETUP  an order-only prerequisite that installs it (or empty)
#   CONFIGS  the configs folder (machines/, hsp/: the trajectories and the blocked-piston test,
#            campaign/: the stages and the report)
# Outputs go to campaign/ beside CONFIGS: the configs name their inputs as ../../campaign/...
.DELETE_ON_ERROR:

# (nproc without OMP_NUM_THREADS, which it would obey: pkmctl runs single-threaded, make need not)
JOBS ?= $(shell env -u OMP_NUM_THREADS -u OMP_THREAD_LIMIT nproc 2>/dev/null || sysctl -n hw.ncpu 2>/dev/null || echo 1)
ifeq ($(CAMPAIGN_SERVED),)  # (the make inside `pkmctl serve`, below, shares its parent's jobs)
MAKEFLAGS += -j$(JOBS)
endif
QUIET ?=
RUN = @PKMCTL_PROGRESS=0 $(PKMCTL)

H := $(CONFIGS)/hsp
C := $(CONFIGS)/campaign
OUT := campaign
MACHINE ?= $(CONFIGS)/machines/hsp.yaml

IDENTIFICATION := identification_multisine identification_mechanism
TASKS := heave_10hz road_demanding
TRAJ_FILES := $(IDENTIFICATION:%=$(OUT)/%.h5) $(TASKS:%=$(OUT)/%.h5)
RUN_FILES := $(IDENTIFICATION:%=$(OUT)/%_run.h5)
ACTUATORS := $(OUT)/actuators.csv
MECHANISM := $(OUT)/mechanism.h5
TRACKING := $(OUT)/tracking_heave.h5 $(OUT)/tracking_road.h5
# drive-file iteration first: it is the campaign's headline, the paper's laws fill the other core
LAWS := drive_file phase_lead contraction_mapping
HEAVE_STUDIES := $(LAWS:%=heave_%)
ROAD_STUDIES := $(LAWS:%=road_%)
STUDY_FILES := $(HEAVE_STUDIES:%=$(OUT)/studies/%.h5) $(ROAD_STUDIES:%=$(OUT)/studies/%.h5)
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
	@echo "identified cylinders: $(ACTUATORS); tracking: $(OUT)/tracking_heave.csv, $(OUT)/tracking_road.csv"
	@echo "report: $(REPORT) and $(OUT)/report/report.pdf (figures as PNG and PDF in $(OUT)/report/figures/)"
endif

$(OUT)/.exists:
	mkdir -p $(OUT) && touch $@

$(OUT)/studies/.exists: | $(OUT)/.exists
	mkdir -p $(OUT)/studies && touch $@

$(TRAJ_FILES): $(OUT)/%.h5: $(H)/%.yaml $(MACHINE) | $(SETUP) $(OUT)/.exists
	$(RUN) design-trajectory $< -o $@ $(QUIET)

$(RUN_FILES): $(OUT)/%_run.h5: $(C)/simulate_%.yaml $(OUT)/%.h5 $(MACHINE) | $(SETUP) $(OUT)/.exists
	$(RUN) simulate $< -t $(OUT)/$*.h5 -o $@ $(QUIET)

$(OUT)/blocked_piston.h5: $(H)/blocked_piston.yaml $(MACHINE) | $(SETUP) $(OUT)/.exists
	$(RUN) blocked-piston-test $< -o $@ $(QUIET)

$(ACTUATORS): $(C)/identify_actuators.yaml $(OUT)/identification_multisine_run.h5 $(OUT)/blocked_piston.h5 \
		$(MACHINE) | $(SETUP)
	$(RUN) identify-actuators $< -o $@ $(QUIET)

$(MECHANISM): $(C)/identify_mechanism.yaml $(RUN_FILES) $(IDENTIFICATION:%=$(OUT)/%.h5) $(MACHINE) | $(SETUP)
	$(RUN) identify $< -o $@ $(QUIET)

$(OUT)/tracking_heave.h5: $(C)/tracking_heave.yaml $(OUT)/heave_10hz.h5
$(OUT)/tracking_road.h5: $(C)/tracking_road.yaml $(OUT)/road_demanding.h5
$(TRACKING): $(OUT)/tracking_%.h5: $(ACTUATORS) $(MECHANISM) $(MACHINE) | $(SETUP)
	$(RUN) evaluate-actuator-feedforward $(C)/tracking_$*.yaml -o $@ $(QUIET)

$(HEAVE_STUDIES:%=$(OUT)/studies/%.h5): $(OUT)/studies/%.h5: $(C)/%.yaml $(OUT)/heave_10hz.h5 $(MACHINE) \
		| $(SETUP) $(OUT)/studies/.exists
	$(RUN) ilc-run $< -o $@ $(QUIET)

$(ROAD_STUDIES:%=$(OUT)/studies/%.h5): $(OUT)/studies/%.h5: $(C)/%.yaml $(OUT)/road_demanding.h5 $(MACHINE) \
		| $(SETUP) $(OUT)/studies/.exists
	$(RUN) ilc-run $< -o $@ $(QUIET)

$(REPORT): $(C)/report.yaml $(ACTUATORS) $(TRACKING) $(STUDY_FILES) $(MACHINE) | $(SETUP)
	$(RUN) report $< -o $(OUT)/report $(QUIET)

clean-campaign:
	rm -rf $(OUT)

.PHONY: campaign clean-campaign
