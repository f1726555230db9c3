# noise study (Figure 10), decentralised PD alone (no feedforward): sensor noise level 0, norm_optimal on the circle
# A study of the learning laws (docs/learning-laws.md); run it with
#   pkmctl ilc-run configs/studies/noise_0_circle_no_pd.yaml
# after `make campaign` has made the task trajectories. Every truth effect on.
machine: ../machines/palida.yaml
trajectory: ../../campaign/circle.h5
output: ../../campaign/studies/noise_0_circle_no_pd.h5
seed: 300
trials: 20
law: {kind: norm_optimal, change_weight: 0.5}
feedback: {law: pd}
nominal_feedforward: false
noise_level: 0
