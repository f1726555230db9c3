# ILC on the learning circle of docs/ilc-studies.md (contraction_mapping), decentralised PD with the nominal
# feedforward, every truth effect on, nominal noise; 20 trials.
machine: ../machines/palida.yaml
trajectory: ../../campaign/circle.h5
output: ../../campaign/ilc_circle_cm.h5
seed: 100
trials: 20
# contraction mapping weighted below the strut-space modes, 0.3 of its bound (docs/ilc-studies.md)
law: {kind: contraction_mapping, gain_fraction: 0.3, weighting: {corner_hz: 7.0, high_fraction: 0.2}}
feedback: {law: pd}
nominal_feedforward: true
