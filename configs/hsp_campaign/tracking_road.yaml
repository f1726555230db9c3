# Tracking of the road profile (../hsp/road.yaml: 1-50 Hz in heave, roll and pitch) per
# controller variant, every truth effect on, nominal noise, the monitors off (docs/hsp.md, The HSP
# campaign): no feedforward, the paper's velocity feedforward, the preset's own full feedforward, the
# identified actuator model alone, and it with the identified mechanism's rigid bodies.
machine: ../machines/hsp.yaml
trajectory: ../../campaign/road.h5
actuators: ../../campaign/actuators.csv
parameters: ../../campaign/mechanism.h5
output: ../../campaign/tracking_road.h5
seed: 22
variants: [none, velocity, controller, actuator, full]
