# Golden campaign: a short validation circle (0.3 m diameter, 1 m/s, one lap, 0.3 s ramps).
machine: ../../../../configs/machines/palida.yaml
output: ../../campaign/validation_circle.h5
trajectory: {kind: circle, centre: [0.0, 0.0, 0.65], radius: 0.15, path_speed: 1.0, laps: 1, ramp_time: 0.3}
