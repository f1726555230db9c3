# Golden campaign: tracking of the short validation circle with and without feedforward.
machine: ../../../../configs/machines/palida.yaml
trajectory: ../../campaign/validation_circle.h5
parameters: ../../campaign/parameters.h5
output: ../../campaign/tracking.h5
seed: 21
variants: [pd, rigid_body, rigid_body_friction, exact]
