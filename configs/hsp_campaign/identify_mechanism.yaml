# The mechanism's base parameters (PaLiDA's symmetric-leg model) from the large slow motions and the
# multisine, validated on the standard regime (docs/hsp.md: the platform's parameters are identifiable,
# the legs' are not; the condition number is about 1.1e3, hence max_condition 1e4).
machine: ../machines/hsp.yaml
output: ../../campaign/mechanism.h5
measurements:
  - {measurement: ../../campaign/identification_mechanism_run.h5, trajectory: ../../campaign/identification_mechanism.h5}
  - {measurement: ../../campaign/identification_multisine_run.h5, trajectory: ../../campaign/identification_multisine.h5}
model: {legs: symmetric, cardan_friction: true}
derivatives: {route: zero_phase}
estimator: {weights: ols, max_condition: 10000.0}
coulomb_exclusion: {factor: 3.0, min_speed: 0.02}
