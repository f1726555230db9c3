# The square under decentralised PD, every truth effect of the preset on.
machine: ../machines/palida.yaml
trajectory: ../../campaign/square.h5
output: ../../campaign/square_pd.h5
seed: 1
feedback: {law: pd}
