# Golden campaign: the report of the small campaign.
machine: ../../../../configs/machines/palida.yaml
output: ../../campaign/report
title: "Golden campaign (small): every stage once"
excitation: {trajectory: ../../campaign/excitation.h5, measurement: ../../campaign/excitation_pd.h5}
parameters: ../../campaign/parameters.h5
tracking: ../../campaign/tracking.h5
learning:
  - {artefact: ../../campaign/studies/circle_pl_decentralised.h5, task: circle, loop: decentralised}
  - {artefact: ../../campaign/studies/circle_cm_decentralised.h5, task: circle, loop: decentralised}
