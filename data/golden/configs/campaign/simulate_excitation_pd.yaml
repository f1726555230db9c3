# Golden campaign: the excitation trajectory under decentralised PD, every truth effect on.
machine: ../../../../configs/machines/palida.yaml
trajectory: ../../campaign/excitation.h5
output: ../../campaign/excitation_pd.h5
seed: 1
feedback: {law: pd}
