# Golden campaign: a short hand-chosen Fourier excitation (one period of 0.5 Hz, three harmonics).
machine: ../../../../configs/machines/palida.yaml
output: ../../campaign/excitation.h5
trajectory:
  kind: fourier
  fundamental_hz: 0.5
  periods: 1
  fade_time: 0.4          # s
  offset: [0.0, 0.0, 0.65, 0.0, 0.0, 0.0]
  a:
    - [0.060, 0.015, 0.008]
    - [0.040, -0.020, 0.006]
    - [0.030, 0.010, -0.006]
    - [0.080, 0.020, 0.010]
    - [0.060, -0.030, 0.012]
    - [0.120, 0.030, -0.015]
  b:
    - [0.0, 0.020, -0.006]
    - [0.020, 0.0, 0.008]
    - [0.0, -0.012, 0.004]
    - [0.0, 0.030, 0.010]
    - [0.030, 0.0, -0.010]
    - [0.0, 0.040, 0.012]
