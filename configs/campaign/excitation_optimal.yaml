# An optimised excitation (eqs. 9-11): five harmonics of 0.4 Hz per pose coordinate, minimising the
# condition number of the column-scaled base regressor inside every limit of the machine.
machine: ../machines/palida.yaml
output: ../../campaign/excitation_optimal.h5
trajectory:
  kind: excitation
  fundamental_hz: 0.4
  harmonics: 5
  periods: 4
  fade_time: 0.5
  criterion: condition
  force_margin: 0.8          # of the 200 N limit, for the nominal model's forces
  stroke_margin: 0.01        # m at both ends of the stroke
  tilt_max_deg: 25.0
  box: {x: [-0.2, 0.2], y: [-0.2, 0.2], z: [0.5, 0.85]}
  start_amplitude: [0.05, 0.05, 0.05, 0.15, 0.15, 0.3]
  starts: 20
  refine: 1
  max_iterations: 80
  grid_points: 150
  seed: 0
