# Tracking of the demanding road profile (../hsp/road_demanding.yaml: 4-50 Hz, 3 g RMS in heave, and
# roll and pitch) per controller variant, every truth effect on, nominal noise, the monitors off
# (docs/hsp.md, The HSP campaign): no feedforward, the paper's velocity feedforward, the preset's own
# full feedforward, the identified actuator model alone, and it with the identified mechanism's rigid
# bodies.
machine: ../machines/hsp.yaml
trajectory: ../../campaign/road_demanding.h5
actuators: ../../campaign/actuators.csv
parameters: ../../campaign/mechanism.h5
output: ../../campaign/tracking_road.h5
seed: 22
variants: [none, velocity, controller, actuator, full]
