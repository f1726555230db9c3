# A road-like random profile on the HSP (docs/hsp.md, Vibration trajectories): a flat acceleration PSD
# from 1 to 50 Hz in heave, roll and pitch, lines every 1 Hz (period_s 1 s) with random phases from
# the seed, 4 periods at full amplitude, as a `design-trajectory` config. Heave 0.4 (m/s^2)^2/Hz is
# about 4.5 m/s^2 RMS of the platform's vertical acceleration (sqrt(0.4 x 50)).
machine: ../machines/hsp.yaml
trajectory:
  kind: road
  offset: [0.0, 0.0, 0.605, 0.0, 0.0, 0.0]
  quantity: acceleration
  psd: [0.0, 0.0, 0.4, 0.0, 2.0, 2.0]      # (m/s^2)^2/Hz for z; (rad/s^2)^2/Hz for roll and pitch
  slope: 0.0
  band_hz: [1.0, 50.0]
  period_s: 1.0
  periods: 4
  seed: 0
  fade_time: 0.2
  sample_time: 0.0002                      # the controller's 5 kHz
  rest_before: 0.05
  rest_after: 0.05
