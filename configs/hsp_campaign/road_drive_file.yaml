# Drive-file iteration on the demanding road profile (../hsp/road_demanding.yaml), from a trial 0 with
# the preset's full feedforward, every truth effect and the noise on, 10 trials (docs/hsp.md, The HSP
# campaign): the cut-off 140 Hz, min_gain lowered to 3e-4, the response measured once around the
# motion from a 1 s multisine up to 450 Hz of 20 um RMS (with 0.5 s its coherence ends the usable
# band at 166-170 Hz, below this cut-off's taper).
machine: ../machines/hsp.yaml
trajectory: ../../campaign/road_demanding.h5
output: ../../campaign/studies/road_drive_file.h5
seed: 400
trials: 10
law: {kind: drive_file, cutoff_hz: 140.0, gain: 0.8, gain_after: 0.3, min_gain: 0.0003}
nominal_feedforward: true
measurement: {period_s: 1.0, top_hz: 450.0, rms: 2.0e-5}
