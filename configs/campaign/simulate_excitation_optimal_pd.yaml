# The optimised excitation run: decentralised PD with the nominal (CAD) feedforward, every truth
# effect of the preset on.
machine: ../machines/palida.yaml
trajectory: ../../campaign/excitation_optimal.h5
output: ../../campaign/excitation_optimal_pd.h5
seed: 11
feedback: {law: pd}
nominal_feedforward: true
