# Tracking of the paper's 0.3 m circle at 1 m/s under PD alone and with each feedforward variant,
# every truth effect on, nominal noise (Figures 6 and 7 of the paper).
machine: ../machines/palida.yaml
trajectory: ../../campaign/validation_circle.h5
parameters: ../../campaign/parameters.h5
output: ../../campaign/tracking.h5
seed: 21
variants: [pd, rigid_body, rigid_body_friction, nominal, exact]
