# the paper's per-strut phase_lead design on the square (expected to fail the coupled gate under PD)
# A study of the paper's learning control (docs/ilc-studies.md); run it with
#   pkmctl ilc-run configs/studies/square_pl_paper_per_strut.yaml
# after `make campaign` has made the task trajectories. Every truth effect on.
machine: ../machines/palida.yaml
trajectory: ../../campaign/square.h5
output: ../../campaign/studies/square_pl_paper_per_strut.h5
seed: 200
trials: 20
law: {kind: phase_lead, design: per_strut}
feedback: {law: pd}
nominal_feedforward: true
