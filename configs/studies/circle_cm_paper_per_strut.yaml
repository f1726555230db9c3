# the paper's per-strut contraction_mapping design on the circle (expected to fail the coupled gate under PD)
# A study of the paper's learning control (docs/ilc-studies.md); run it with
#   pkmctl ilc-run configs/studies/circle_cm_paper_per_strut.yaml
# after `make campaign` has made the task trajectories. Every truth effect on.
machine: ../machines/palida.yaml
trajectory: ../../campaign/circle.h5
output: ../../campaign/studies/circle_cm_paper_per_strut.h5
seed: 200
trials: 20
law: {kind: contraction_mapping, design: per_strut}
feedback: {law: pd}
nominal_feedforward: true
