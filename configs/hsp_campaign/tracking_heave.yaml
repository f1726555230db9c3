# Tracking of the standard regime (../hsp/heave_10hz.yaml: 10 Hz, 25 mm peak to peak in heave) per
# controller variant, every truth effect on, nominal noise, the monitors off (docs/hsp.md, The HSP
# campaign): no feedforward, the paper's velocity feedforward, the preset's own full feedforward, the
# identified actuator model alone, and it with the identified mechanism's rigid bodies.
machine: ../machines/hsp.yaml
trajectory: ../../campaign/heave_10hz.h5
actuators: ../../campaign/actuators.csv
parameters: ../../campaign/mechanism.h5
output: ../../campaign/tracking_heave.h5
seed: 21
variants: [none, velocity, controller, actuator, full]
