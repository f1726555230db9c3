# The validation_circle under decentralised PD, every truth effect of the preset on.
machine: ../machines/palida.yaml
trajectory: ../../campaign/validation_circle.h5
output: ../../campaign/validation_circle_pd.h5
seed: 1
feedback: {law: pd}
