# The HSP's closed loop on the mechanism's excitation (../hsp/identification_mechanism.yaml: large slow
# motions), every truth effect on, nominal noise: the run the mechanism is identified from.
machine: ../machines/hsp.yaml
trajectory: ../../campaign/identification_mechanism.h5
output: ../../campaign/identification_mechanism_run.h5
seed: 2
