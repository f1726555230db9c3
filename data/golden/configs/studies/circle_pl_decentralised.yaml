# Golden campaign: phase_lead on the short circle, decentralised PD, three trials.
machine: ../../../../configs/machines/palida.yaml
trajectory: ../../campaign/circle.h5
output: ../../campaign/studies/circle_pl_decentralised.h5
seed: 200
trials: 3
law: {kind: phase_lead, design: coupled, gain_fraction: 0.5}
feedback: {law: pd}
nominal_feedforward: false
