# contraction_mapping on the square, decentralised_ff loop, 20 trials; the closed loop measured around the circle
# A study of the paper's learning control (docs/ilc-studies.md); run it with
#   pkmctl ilc-run configs/studies/square_cm_decentralised_ff_circle_frf.yaml
# after `make campaign` has made the task trajectories. Every truth effect on.
machine: ../machines/palida.yaml
trajectory: ../../campaign/square.h5
output: ../../campaign/studies/square_cm_decentralised_ff_circle_frf.h5
seed: 200
trials: 20
# contraction mapping weighted below the strut-space modes, 0.3 of its bound (docs/ilc-studies.md)
law: {kind: contraction_mapping, design: coupled, gain_fraction: 0.3, weighting: {corner_hz: 7.0, high_fraction: 0.2}}
feedback: {law: pd}
nominal_feedforward: true
measurement: {trajectory: ../../campaign/circle.h5}  # the square's dwells at rest spoil a response measured around it
