# The HSP campaign's report (docs/hsp.md, The HSP campaign): the HSP's claims with their verdicts,
# the identified cylinders, the tracking per controller variant and the learning runs, from the
# artefacts `make campaign` writes. Paths are relative to this file.
machine: ../machines/hsp.yaml
output: ../../campaign/report
title: "HSP-like hydraulic hexapod: actuator identification, feedforward and drive-file iteration"
actuators: ../../campaign/actuators.csv
tracking:
  - {artefact: ../../campaign/tracking_heave.h5, task: standard regime}
  - {artefact: ../../campaign/tracking_road.h5, task: demanding road profile}
learning:
  - {artefact: ../../campaign/studies/heave_drive_file.h5, task: standard regime}
  - {artefact: ../../campaign/studies/heave_phase_lead.h5, task: standard regime}
  - {artefact: ../../campaign/studies/heave_contraction_mapping.h5, task: standard regime}
  - {artefact: ../../campaign/studies/road_drive_file.h5, task: demanding road profile}
  - {artefact: ../../campaign/studies/road_phase_lead.h5, task: demanding road profile}
  - {artefact: ../../campaign/studies/road_contraction_mapping.h5, task: demanding road profile}
