# The paper's phase lead law with its defaults on the standard regime (10 Hz, 25 mm peak to peak in heave), the same
# trial 0, trials and response measurement as heave_drive_file.yaml (docs/hsp.md, The HSP campaign).
machine: ../machines/hsp.yaml
trajectory: ../../campaign/heave_10hz.h5
output: ../../campaign/studies/heave_phase_lead.h5
seed: 300
trials: 10
law: {kind: phase_lead}
nominal_feedforward: true
measurement: {period_s: 0.5, top_hz: 450.0, rms: 2.0e-5}
