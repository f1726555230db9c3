# noise study (Figure 10), decentralised PD alone (no feedforward): sensor noise level 4, phase_lead on the circle
# A study of the paper's learning control (docs/ilc-studies.md); run it with
#   pkmctl ilc-run configs/studies/noise_4_circle_pl_pd.yaml
# after `make campaign` has made the task trajectories. Every truth effect on.
machine: ../machines/palida.yaml
trajectory: ../../campaign/circle.h5
output: ../../campaign/studies/noise_4_circle_pl_pd.h5
seed: 300
trials: 20
# phase lead: lead and cutoff tuned at the full gain 1/G(0), learning at half of it (docs/ilc-studies.md)
law: {kind: phase_lead, design: coupled, gain_fraction: 0.5}
feedback: {law: pd}
nominal_feedforward: false
noise_level: 4
