# The HSP's standard regime in heave: 10 Hz at 25 mm peak to peak (12.5 mm amplitude), 10 periods,
# as the Fourier series of one harmonic about the home pose (docs/hsp.md, Vibration trajectories).
machine: ../machines/hsp.yaml
trajectory:
  kind: fourier
  fundamental_hz: 10.0
  a: [[0.0], [0.0], [0.0125], [0.0], [0.0], [0.0]]   # m, m, m, rad, rad, rad: sine amplitudes
  b: [[0.0], [0.0], [0.0], [0.0], [0.0], [0.0]]
  offset: [0.0, 0.0, 0.605, 0.0, 0.0, 0.0]
  periods: 10
  fade_time: 0.1
  sample_time: 0.0002                               # the controller's 5 kHz
  rest_before: 0.05
  rest_after: 0.05
