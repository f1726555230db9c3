# Each cylinder's flow gain, bulk modulus and valve frequency from the multisine run, its null and
# internal leakage from the blocked-piston test (docs/hsp.md, Actuator identification).
machine: ../machines/hsp.yaml
output: ../../campaign/actuators.csv
measurements:
  - {measurement: ../../campaign/identification_multisine_run.h5}
  - {measurement: ../../campaign/blocked_piston.h5, blocked: true}
chamber: {cutoff_hz: 60.0, valve_frequency_range: 0.2, leakage_max_relative_std: 0.1}
