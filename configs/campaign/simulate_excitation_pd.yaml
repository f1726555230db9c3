# The excitation run: decentralised PD with the nominal (CAD) feedforward, so that the machine
# follows the designed series closely; every truth effect of the preset on.
machine: ../machines/palida.yaml
trajectory: ../../campaign/excitation.h5
output: ../../campaign/excitation_pd.h5
seed: 11
feedback: {law: pd}
nominal_feedforward: true
