# phase_lead on the square, centralised loop, 20 trials
# A study of the paper's learning control (docs/ilc-studies.md); run it with
#   pkmctl ilc-run configs/studies/square_pl_centralised.yaml
# after `make campaign` has made the task trajectories. Every truth effect on.
machine: ../machines/palida.yaml
trajectory: ../../campaign/square.h5
output: ../../campaign/studies/square_pl_centralised.h5
seed: 200
trials: 20
law: {kind: phase_lead, design: coupled}
feedback: {law: computed_force}
nominal_feedforward: true
