# The standard regime in heave with a fault: strut 4's chamber B vented to the tank at 0.4 s (a
# broken hose). The chamber pressure monitor trips, the controlled stop brings the platform home,
# `pkmctl simulate` writes the measurement with its safety/ group and exits 1 (docs/safety.md).
machine: ../machines/hsp.yaml
trajectory: heave_10hz.h5
seed: 1
faults:
  broken_hose: {strut: 4, time: 0.4, chamber: B}
