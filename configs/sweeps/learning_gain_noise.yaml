# Learning gain x sensor noise (`make sweeps`): both laws of the noise study (configs/studies/
# noise_1_circle_pl.yaml and _cm.yaml: the circle under decentralised PD with the nominal
# feedforward, every truth effect on, 20 trials) at gain fractions 0.25 to 1 of their tuned gain
# (phase lead: of 1/|G(0)|; contraction mapping: of its bound 2 / ||W^{1/2} P||^2) and sensor noise
# 0 to 4 times nominal. The table holds e_RMS of the last trial, the noise floor and their ratio
# (the worst strut's), and the coupled convergence factor; a design the gate refuses is a failed
# point with its message.
output: ../../campaign/sweeps/learning_gain_noise
stages:
  - {name: learn, command: ilc-run, config: ../studies/noise_1_circle_pl.yaml}
points:
  grid:
    learn.law:
      - {kind: phase_lead, design: coupled}
      - {kind: contraction_mapping, design: coupled, weighting: {corner_hz: 7.0, high_fraction: 0.2}}
    learn.law.gain_fraction: [0.25, 0.5, 0.75, 1.0]
    learn.noise_level: [0, 0.5, 1, 2, 4]
figures:
  - {name: e_rms_first, stage: learn, quantity: e_rms_first}
  - {name: e_rms_last, stage: learn, quantity: e_rms_last}
  - {name: noise_floor, stage: learn, quantity: noise_floor}
  - {name: e_rms_last_over_floor, stage: learn, quantity: e_rms_last_over_floor}
  - {name: gate_factor, stage: learn, quantity: gate_factor}
