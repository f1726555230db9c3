# Golden campaign: a short learning circle (radius 0.1 m, 0.5 m/s, one lap, 0.3 s ramps).
machine: ../../../../configs/machines/palida.yaml
output: ../../campaign/circle.h5
trajectory: {kind: circle, centre: [0.0, 0.0, 0.65], radius: 0.1, path_speed: 0.5, laps: 1, ramp_time: 0.3}
