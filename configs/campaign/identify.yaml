# Identification from the excitation run, validated on the paper's 0.3 m circle at 1 m/s.
# Derivatives: the zero-phase route (cutoff chosen for the sensor noise). On this hand-chosen
# excitation with every truth effect on, the Fourier route gave worse validation residuals; the
# optimised excitation is still to come. Samples where a strut moves slower than 20 mm/s (forty times
# the plant's smoothing velocity of the Coulomb sign) or than 3 times its speed jitter are left out.
machine: ../machines/palida.yaml
output: ../../campaign/parameters.h5
measurements:
  - {measurement: ../../campaign/excitation_pd.h5, trajectory: ../../campaign/excitation.h5}
validation:
  - {measurement: ../../campaign/validation_circle_pd.h5, trajectory: ../../campaign/validation_circle.h5}
model: {legs: symmetric, cardan_friction: false, offsets: false}
derivatives: {route: zero_phase}
estimator: {weights: ols}
coulomb_exclusion: {factor: 3.0, min_speed: 0.02}
