# noise study (Figure 10): sensor noise level 2, contraction_mapping on the circle
# A study of the paper's learning control (docs/ilc-studies.md); run it with
#   pkmctl ilc-run configs/studies/noise_2_circle_cm.yaml
# after `make campaign` has made the task trajectories. Every truth effect on.
machine: ../machines/palida.yaml
trajectory: ../../campaign/circle.h5
output: ../../campaign/studies/noise_2_circle_cm.h5
seed: 300
trials: 20
# contraction mapping weighted below the strut-space modes, 0.3 of its bound (docs/ilc-studies.md)
law: {kind: contraction_mapping, design: coupled, gain_fraction: 0.3, weighting: {corner_hz: 7.0, high_fraction: 0.2}}
feedback: {law: pd}
nominal_feedforward: true
noise_level: 2
