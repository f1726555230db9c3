# The learning circle under decentralised PD, every truth effect of the preset on.
machine: ../machines/palida.yaml
trajectory: ../../campaign/circle.h5
output: ../../campaign/circle_pd.h5
seed: 1
feedback: {law: pd}
