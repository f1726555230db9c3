# Identification from the optimised excitation run, validated on the paper's 0.3 m circle at 1 m/s.
# Derivatives: the zero-phase route (filtered differences, cutoff chosen for the sensor noise). The
# Fourier route (a series of the excitation's five harmonics) gives honest uncertainty when the plant
# is the model (benchmarks/study_identification.py), but with every truth effect on it misses the
# closed loop's response to the motors' force ripple, and its feedforward tracked the validation
# circle 1.5 times worse than this route's. Samples where a strut moves slower than 20 mm/s (forty
# times the plant's smoothing velocity of the Coulomb sign) or than 3 times its speed jitter are
# left out. The model has a stiffness per strut about its home length (`strut_stiffness`): without it the
# plant's cable drag (30 N/m) biased the gravity parameters (m_plat 11.1 kg for 10.2) and strut 1's
# feedforward tracked the circle 1.31 times worse than the exact parameters (docs/feedforward.md).
machine: ../machines/palida.yaml
output: ../../campaign/parameters.h5
measurements:
  - {measurement: ../../campaign/excitation_optimal_pd.h5, trajectory: ../../campaign/excitation_optimal.h5}
validation:
  - {measurement: ../../campaign/validation_circle_pd.h5, trajectory: ../../campaign/validation_circle.h5}
model: {legs: symmetric, cardan_friction: false, strut_stiffness: true}   # a stiffness per strut
derivatives: {route: zero_phase}
estimator: {weights: ols}
coulomb_exclusion: {factor: 3.0, min_speed: 0.02}
