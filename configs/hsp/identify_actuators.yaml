# Identification of the HSP's cylinders from the multisine run (docs/hsp.md, Actuator
# identification): `pkmctl simulate configs/hsp/simulate_identification_multisine.yaml -o
# configs/hsp/identification_multisine_measurement.h5`, then
# `pkmctl identify-actuators configs/hsp/identify_actuators.yaml -o hsp_actuators.csv`. From normal
# motion the leakage is reported unidentifiable; add a blocked-piston test's measurement artefact
# ({measurement: ..., blocked: true}: a real machine's, or `pkmctl.blocked_piston_test` written by
# `pkmctl.layouts.measurement.write_hydraulic_record`) to identify it.
machine: ../machines/hsp.yaml
measurements:
  - {measurement: identification_multisine_measurement.h5}
chamber: {cutoff_hz: 60.0, valve_frequency_range: 0.2, leakage_max_relative_std: 0.1}
