# phase_lead on the circle, decentralised loop, 20 trials
# A study of the paper's learning control (docs/ilc-studies.md); run it with
#   pkmctl ilc-run configs/studies/circle_pl_decentralised.yaml
# after `make campaign` has made the task trajectories. Every truth effect on.
machine: ../machines/palida.yaml
trajectory: ../../campaign/circle.h5
output: ../../campaign/studies/circle_pl_decentralised.h5
seed: 200
trials: 20
# phase lead: lead and cutoff tuned at the full gain 1/G(0), learning at half of it (docs/ilc-studies.md)
law: {kind: phase_lead, design: coupled, gain_fraction: 0.5}
feedback: {law: pd}
nominal_feedforward: false
