# The HSP's closed loop on the hydraulics' identification multisine (../hsp/identification_multisine.yaml),
# every truth effect on, nominal noise: the run the cylinders are identified from.
machine: ../machines/hsp.yaml
trajectory: ../../campaign/identification_multisine.h5
output: ../../campaign/identification_multisine_run.h5
seed: 1
