# The HSP's closed loop on the identification multisine (identification_multisine.yaml, made by
# `pkmctl design-trajectory configs/hsp/identification_multisine.yaml -o configs/hsp/identification_multisine.h5`),
# every truth effect on, nominal noise.
machine: ../machines/hsp.yaml
trajectory: identification_multisine.h5
seed: 1
