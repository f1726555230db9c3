# An explicit Fourier-series trajectory (eq. 10 of the paper) from given coefficients: per pose
# coordinate q_k(t) = offset_k + w(t) sum_l [a_kl sin(2 pi l f t) + b_kl cos(2 pi l f t)],
# with w a smooth fade-in and fade-out, so that the motion starts and ends at rest at the offset.
# Rows: x, y, z (m), roll, pitch, yaw (rad); columns: harmonics 1..n.
machine: ../machines/palida.yaml
output: ../../campaign/fourier_example.h5
trajectory:
  kind: fourier
  fundamental_hz: 0.5
  periods: 2
  fade_time: 0.5          # s
  offset: [0.0, 0.0, 0.65, 0.0, 0.0, 0.0]
  a:
    - [0.040, 0.010, 0.005]
    - [0.030, -0.010, 0.004]
    - [0.020, 0.005, 0.002]
    - [0.050, 0.010, 0.005]
    - [0.040, -0.010, 0.005]
    - [0.080, 0.020, 0.010]
  b:
    - [0.0, 0.010, 0.0]
    - [0.010, 0.0, 0.005]
    - [0.0, 0.005, 0.0]
    - [0.0, 0.010, 0.0]
    - [0.010, 0.0, 0.005]
    - [0.0, 0.010, 0.0]
