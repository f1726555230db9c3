# phase_lead on the square, centralised loop, 20 trials; the closed loop measured around the circle, cutoff lowered to 15 Hz (below the 24 Hz peak of the coupled factor)
# A study of the paper's learning control (docs/ilc-studies.md); run it with
#   pkmctl ilc-run configs/studies/square_pl_centralised_circle_frf_cut15.yaml
# after `make campaign` has made the task trajectories. Every truth effect on.
machine: ../machines/palida.yaml
trajectory: ../../campaign/square.h5
output: ../../campaign/studies/square_pl_centralised_circle_frf_cut15.h5
seed: 200
trials: 20
law: {kind: phase_lead, design: coupled, cutoff_hz: 15}
feedback: {law: computed_force}
nominal_feedforward: true
measurement: {trajectory: ../../campaign/circle.h5}  # the square's dwells at rest spoil a response measured around it
