# The golden campaign: every stage once on short trajectories with few trials. Its artefacts under
# campaign/ are committed; tests/test_golden.py reruns it in a scratch folder and compares them with
# `pkmctl diff`. Regenerate after an intended change of results: `make golden` at the top level.
PKMCTL ?= pkmctl
SETUP :=
CONFIGS := configs
MACHINE := ../../configs/machines/palida.yaml
EXCITATION := excitation
TRAJECTORIES := circle validation_circle excitation
CIRCLE_STUDIES := circle_pl_decentralised circle_cm_decentralised
SQUARE_STUDIES :=
include ../../configs/campaign.mk
