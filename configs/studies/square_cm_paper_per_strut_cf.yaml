# the paper's per-strut cm design on the square under computed-force feedback + nominal feedforward: does
# decoupling by computed force make the per-strut design pass the coupled gate?
# A study of the paper's learning control (docs/ilc-studies.md); run it with
#   pkmctl ilc-run configs/studies/square_cm_paper_per_strut_cf.yaml
# after `make campaign` has made the task trajectories. Every truth effect on.
machine: ../machines/palida.yaml
trajectory: ../../campaign/square.h5
output: ../../campaign/studies/square_cm_paper_per_strut_cf.h5
seed: 200
trials: 20
law: {kind: contraction_mapping, design: per_strut}
feedback: {law: computed_force}
nominal_feedforward: true
measurement: {trajectory: ../../campaign/circle.h5}  # the square's dwells spoil a response measured around it
