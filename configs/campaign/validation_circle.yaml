# The paper's validation circle: diameter 0.3 m at z = 0.65 m, path speed 1 m/s, one lap.
machine: ../machines/palida.yaml
output: ../../campaign/validation_circle.h5
trajectory:
  kind: circle
  centre: [0.0, 0.0, 0.65]   # m
  radius: 0.15               # m
  path_speed: 1.0            # m/s
  laps: 1
  ramp_time: 0.5             # s
