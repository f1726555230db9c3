# norm_optimal on the square, decentralised loop, 20 trials
# A study of the learning laws (docs/learning-laws.md); run it with
#   pkmctl ilc-run configs/studies/square_no_decentralised.yaml
# after `make campaign` has made the task trajectories. Every truth effect on.
machine: ../machines/palida.yaml
trajectory: ../../campaign/square.h5
output: ../../campaign/studies/square_no_decentralised.h5
seed: 200
trials: 20
# norm-optimal ILC (docs/learning-laws.md), r / q = 0.5
law: {kind: norm_optimal, change_weight: 0.5}
feedback: {law: pd}
nominal_feedforward: false
