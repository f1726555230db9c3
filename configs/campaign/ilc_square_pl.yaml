# ILC on the learning square of DESIGN.md section 5 (phase_lead), decentralised PD with the nominal
# feedforward, every truth effect on, nominal noise; 20 trials.
machine: ../machines/palida.yaml
trajectory: ../../campaign/square.h5
output: ../../campaign/ilc_square_pl.h5
seed: 100
trials: 20
law: phase_lead
feedback: {law: pd}
nominal_feedforward: true
phase_lead: {design: coupled, form: error}
contraction: {gain_fraction: 0.5}
