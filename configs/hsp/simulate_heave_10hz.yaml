# The HSP's closed loop on the standard regime in heave: the decoupled axis controller of the
# preset (full feedforward), every truth effect on.
machine: ../machines/hsp.yaml
trajectory: heave_10hz.h5
seed: 1
