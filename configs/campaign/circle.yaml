# The learning circle of docs/ilc-studies.md: radius 0.2 m at z = 0.65 m, 0.5 m/s, two laps
# between smooth rest-to-rest ramps. Paths are relative to this file.
machine: ../machines/palida.yaml
output: ../../campaign/circle.h5
trajectory:
  kind: circle
  centre: [0.0, 0.0, 0.65]   # m
  radius: 0.2                # m
  path_speed: 0.5            # m/s
  laps: 2
  ramp_time: 0.5             # s, each of the two speed ramps
