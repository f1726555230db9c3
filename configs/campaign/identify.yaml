# Identification from the excitation run, validated on the paper's 0.3 m circle at 1 m/s.
machine: ../machines/palida.yaml
output: ../../campaign/parameters.h5
measurements:
  - {measurement: ../../campaign/excitation_pd.h5, trajectory: ../../campaign/excitation.h5}
validation:
  - {measurement: ../../campaign/validation_circle_pd.h5, trajectory: ../../campaign/validation_circle.h5}
model: {legs: symmetric, cardan_friction: false, offsets: false}
derivatives: {route: fourier}
estimator: {weights: ols}
coulomb_exclusion: {factor: 3.0}
