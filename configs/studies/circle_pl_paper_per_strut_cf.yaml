# the paper's per-strut pl design on the circle under computed-force feedback + nominal feedforward: does
# decoupling by computed force make the per-strut design pass the coupled gate?
# A study of the paper's learning control (docs/ilc-studies.md); run it with
#   pkmctl ilc-run configs/studies/circle_pl_paper_per_strut_cf.yaml
# after `make campaign` has made the task trajectories. Every truth effect on.
machine: ../machines/palida.yaml
trajectory: ../../campaign/circle.h5
output: ../../campaign/studies/circle_pl_paper_per_strut_cf.h5
seed: 200
trials: 20
law: {kind: phase_lead, design: per_strut}
# Forced: with the measured G(0) the coupled gate refuses this design (coupled factor 1.002 at 32 Hz,
# 0.992 per strut alone; docs/ilc-studies.md). The study's question is answered by that factor, which
# the run records, and by how the design then learns; the report's claims judge both.
gate: {force: true}
feedback: {law: computed_force}
nominal_feedforward: true
