# The paper's phase lead law with its defaults on the demanding road profile
# (../hsp/road_demanding.yaml), the same trial 0, trials and response measurement as road_drive_file.yaml
# (docs/hsp.md, The HSP campaign).
machine: ../machines/hsp.yaml
trajectory: ../../campaign/road_demanding.h5
output: ../../campaign/studies/road_phase_lead.h5
seed: 400
trials: 10
law: {kind: phase_lead}
nominal_feedforward: true
measurement: {period_s: 1.0, top_hz: 450.0, rms: 2.0e-5}
