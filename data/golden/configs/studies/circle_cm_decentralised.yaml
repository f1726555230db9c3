# Golden campaign: contraction_mapping on the short circle, decentralised PD, three trials.
machine: ../../../../configs/machines/palida.yaml
trajectory: ../../campaign/circle.h5
output: ../../campaign/studies/circle_cm_decentralised.h5
seed: 200
trials: 3
law: {kind: contraction_mapping, design: coupled, gain_fraction: 0.3, weighting: {corner_hz: 7.0, high_fraction: 0.2}}
feedback: {law: pd}
nominal_feedforward: false
