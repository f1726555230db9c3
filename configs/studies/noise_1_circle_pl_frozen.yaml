# noise study (Figure 10) at nominal noise (level 1), phase_lead on the circle: 20 learning trials, then
# learning frozen for 10 trials (trials 20-29 all run with the correction learned in trials 0-19);
# the mean periodogram of the frozen trials is compared with the noise floor at the task harmonics.
# A study of the paper's learning control (docs/ilc-studies.md); run it with
#   pkmctl ilc-run configs/studies/noise_1_circle_pl_frozen.yaml
# after `make campaign` has made the task trajectories. Every truth effect on.
machine: ../machines/palida.yaml
trajectory: ../../campaign/circle.h5
output: ../../campaign/studies/noise_1_circle_pl_frozen.h5
seed: 300
trials: 30
freeze_after: 20
# phase lead: lead and cutoff tuned at the full gain 1/G(0), learning at half of it (docs/ilc-studies.md)
law: {kind: phase_lead, design: coupled, gain_fraction: 0.5}
feedback: {law: pd}
nominal_feedforward: true
noise_level: 1
