# Golden campaign: identification from the short excitation, validated on the short circle.
machine: ../../../../configs/machines/palida.yaml
output: ../../campaign/parameters.h5
measurements:
  - {measurement: ../../campaign/excitation_pd.h5, trajectory: ../../campaign/excitation.h5}
validation:
  - {measurement: ../../campaign/validation_circle_pd.h5, trajectory: ../../campaign/validation_circle.h5}
model: {legs: symmetric, cardan_friction: false, strut_stiffness: false}
derivatives: {route: zero_phase}
estimator: {weights: ols}
coulomb_exclusion: {factor: 3.0, min_speed: 0.02}
