# The campaign's report: every figure and table of the paper's study, from the artefacts that
# `make campaign` writes. Paths are relative to this file.
machine: ../machines/palida.yaml
output: ../../campaign/report
title: "PaLiDA-like hexapod: identification, feedforward and learning control"
excitation:
  trajectory: ../../campaign/excitation_optimal.h5
  measurement: ../../campaign/excitation_optimal_pd.h5
parameters: ../../campaign/parameters.h5
tracking: ../../campaign/tracking.h5
learning:
  - {artefact: ../../campaign/studies/circle_pl_decentralised.h5, task: circle, loop: decentralised}
  - {artefact: ../../campaign/studies/circle_cm_decentralised.h5, task: circle, loop: decentralised}
  - {artefact: ../../campaign/studies/square_pl_decentralised.h5, task: square, loop: decentralised}
  - {artefact: ../../campaign/studies/square_cm_decentralised.h5, task: square, loop: decentralised}
  - {artefact: ../../campaign/studies/circle_pl_decentralised_ff.h5, task: circle, loop: decentralised_ff}
  - {artefact: ../../campaign/studies/circle_cm_decentralised_ff.h5, task: circle, loop: decentralised_ff}
  - {artefact: ../../campaign/studies/circle_pl_centralised.h5, task: circle, loop: centralised}
  - {artefact: ../../campaign/studies/circle_cm_centralised.h5, task: circle, loop: centralised}
  - {artefact: ../../campaign/studies/square_pl_decentralised_ff_circle_frf.h5, task: square, loop: decentralised_ff}
  - {artefact: ../../campaign/studies/square_cm_decentralised_ff_circle_frf.h5, task: square, loop: decentralised_ff}
  - {artefact: ../../campaign/studies/square_pl_centralised_circle_frf.h5, task: square, loop: centralised}
  - {artefact: ../../campaign/studies/square_cm_centralised_circle_frf.h5, task: square, loop: centralised}
  # the paper's per-strut designs: under PD the coupled gate refuses them (docs/ilc-studies.md); under
  # computed force contraction mapping passes it and phase lead just fails it (run forced: its config)
  - {artefact: ../../campaign/studies/circle_pl_paper_per_strut_cf.h5, task: circle (per-strut design), loop: centralised}
  - {artefact: ../../campaign/studies/circle_cm_paper_per_strut_cf.h5, task: circle (per-strut design), loop: centralised}
actuator: 4
noise_study:   # Figure 10: sensor-noise levels relative to the machine's nominal noise
  - {artefact: ../../campaign/studies/noise_0_circle_pl.h5, level: 0}
  - {artefact: ../../campaign/studies/noise_0p5_circle_pl.h5, level: 0.5}
  - {artefact: ../../campaign/studies/noise_1_circle_pl.h5, level: 1}
  - {artefact: ../../campaign/studies/noise_2_circle_pl.h5, level: 2}
  - {artefact: ../../campaign/studies/noise_4_circle_pl.h5, level: 4}
  - {artefact: ../../campaign/studies/noise_0_circle_cm.h5, level: 0}
  - {artefact: ../../campaign/studies/noise_0p5_circle_cm.h5, level: 0.5}
  - {artefact: ../../campaign/studies/noise_1_circle_cm.h5, level: 1}
  - {artefact: ../../campaign/studies/noise_2_circle_cm.h5, level: 2}
  - {artefact: ../../campaign/studies/noise_4_circle_cm.h5, level: 4}
long_runs:     # the long-term study, 200 trials
  - {artefact: ../../campaign/studies/long_circle_pl.h5, task: circle, loop: decentralised_ff}
  - {artefact: ../../campaign/studies/long_circle_pl_qfilter.h5, task: circle (Q-filter form), loop: decentralised_ff}
  - {artefact: ../../campaign/studies/long_circle_cm.h5, task: circle, loop: decentralised_ff}
# sweeps:      # after `make sweeps` (not part of `make campaign`): a figure and a table of each (docs/report.md)
#   - ../../campaign/sweeps/learning_gain_noise
#   - ../../campaign/sweeps/identification_monte_carlo
