# Drive-file iteration on the standard regime (10 Hz, 25 mm peak to peak in heave), from a trial 0 with the preset's full
# feedforward, every truth effect and the noise on, 10 trials (docs/hsp.md, Drive-file iteration: the
# cut-off and min_gain are the ones that learn best; the response measured once around the motion
# from a 0.5 s multisine up to 450 Hz of 20 um RMS).
machine: ../machines/hsp.yaml
trajectory: ../../campaign/heave_10hz.h5
output: ../../campaign/studies/heave_drive_file.h5
seed: 300
trials: 10
law: {kind: drive_file, cutoff_hz: 150.0, gain: 0.8, gain_after: 0.3, min_gain: 0.0003}
nominal_feedforward: true
measurement: {period_s: 0.5, top_hz: 450.0, rms: 2.0e-5}
