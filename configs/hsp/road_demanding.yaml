# A demanding road-like random profile on the HSP (docs/hsp.md, The HSP campaign), the campaign's road
# task: a flat acceleration PSD of 20 (m/s^2)^2/Hz in heave from 4 to 50 Hz (about 30 m/s^2, 3 g, RMS
# of the platform's vertical acceleration: sqrt(20 x 46)) and 2 (rad/s^2)^2/Hz in roll and pitch,
# lines every 1 Hz (period_s 1 s) with random phases from the seed, 4 periods at full amplitude. The
# band starts at 4 Hz because a flat acceleration PSD puts its travel at the lowest lines: from 1 Hz
# already 4 (m/s^2)^2/Hz in heave leaves the stroke and the 1 m/s (`design-trajectory` refuses it).
# This one: 42 mm of strut travel peak to peak, 0.83 m/s and 87 m/s^2 at most, 2.6 kN of nominal force.
machine: ../machines/hsp.yaml
trajectory:
  kind: road
  offset: [0.0, 0.0, 0.605, 0.0, 0.0, 0.0]
  quantity: acceleration
  psd: [0.0, 0.0, 20.0, 0.0, 2.0, 2.0]     # (m/s^2)^2/Hz for z; (rad/s^2)^2/Hz for roll and pitch
  slope: 0.0
  band_hz: [4.0, 50.0]
  period_s: 1.0
  periods: 4
  seed: 0
  fade_time: 0.2
  sample_time: 0.0002                      # the controller's 5 kHz
  rest_before: 0.05
  rest_after: 0.05
