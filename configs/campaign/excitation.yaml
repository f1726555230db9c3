# A hand-chosen Fourier excitation trajectory (eq. 10), used by the tests: three harmonics of 0.4 Hz on all six
# pose coordinates, four whole periods between smooth fades. Hand-chosen coefficients that stay
# inside the workspace; the optimised design (condition number of the regressor) replaces them
# once `design-trajectory` has `kind: excitation`. Rows x, y, z (m), roll, pitch, yaw (rad).
machine: ../machines/palida.yaml
output: ../../campaign/excitation.h5
trajectory:
  kind: fourier
  fundamental_hz: 0.4
  periods: 4
  fade_time: 0.5          # s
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
