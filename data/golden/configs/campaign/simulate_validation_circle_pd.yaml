# Golden campaign: the validation_circle trajectory under decentralised PD, every truth effect on.
machine: ../../../../configs/machines/palida.yaml
trajectory: ../../campaign/validation_circle.h5
output: ../../campaign/validation_circle_pd.h5
seed: 1
feedback: {law: pd}
