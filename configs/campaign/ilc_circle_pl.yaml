# ILC on the learning circle of docs/ilc-studies.md (phase_lead), decentralised PD with the nominal
# feedforward, every truth effect on, nominal noise; 20 trials.
machine: ../machines/palida.yaml
trajectory: ../../campaign/circle.h5
output: ../../campaign/ilc_circle_pl.h5
seed: 100
trials: 20
# phase lead: lead and cutoff tuned at the full gain 1/G(0), learning at half of it (docs/ilc-studies.md)
law: {kind: phase_lead, design: coupled, form: error, gain_fraction: 0.5}
feedback: {law: pd}
nominal_feedforward: true
