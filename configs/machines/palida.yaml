# PaLiDA-like hexapod with linear direct drives.
# ASSUMED, plausible values after docs/conventions.md: NOT published PaLiDA data.
# SI units throughout: m, kg, kg m^2, s, N, N s/m, rad (angles named *_deg are in degrees).
name: palida
description: PaLiDA-like 6-UPS hexapod with linear direct drives (assumed values, not published data)
gravity: 9.81                      # m/s^2, acting along -z
geometry:
  base_radius: 0.35                # m, cardan centres in z = 0
  base_pair_centres_deg: [0.0, 120.0, 240.0]
  base_pair_spread_deg: 20.0       # angle between the two points of a pair
  platform_radius: 0.12            # m, ball-joint centres in the platform's joint plane
  platform_pair_centres_deg: [60.0, 180.0, 300.0]
  platform_pair_spread_deg: 20.0
  home_pose: [0.0, 0.0, 0.65, 0.0, 0.0, 0.0]   # x, y, z (m), roll, pitch, yaw (rad); struts 0.7036 m
platform:
  mass: 4.0                        # kg
  com: [0.0, 0.0, 0.02]            # m, platform frame, above the joint plane
  inertia: [[0.03, 0.0, 0.0], [0.0, 0.03, 0.0], [0.0, 0.0, 0.05]]   # kg m^2 about the COM
stator:
  mass: 2.5                        # kg, per leg
  com_distance: 0.10               # m from the cardan centre along the strut
  inertia: [[0.0435, 0.0, 0.0], [0.0, 0.0435, 0.0], [0.0, 0.0, 0.0025]]   # kg m^2, stator frame
slider:
  mass: 1.0                        # kg, per leg
  com_from_tip: 0.30               # m back from the platform joint along the strut
  inertia: [[0.041, 0.0, 0.0], [0.0, 0.041, 0.0], [0.0, 0.0, 0.0005]]     # kg m^2, stator frame
limits:
  stroke: [0.50, 1.00]             # m, cardan centre to platform joint centre
  cardan_max_deg: 45.0             # per hinge
  ball_max_deg: 40.0               # strut against the platform normal
  force_max: 200.0                 # N per actuator
  velocity_max: 2.0                # m/s per strut
  acceleration_max: 150.0          # m/s^2 per strut
  jacobian_condition_max: 100.0    # condition number of the strut Jacobian
friction:                          # the identification model's friction (eq. 2)
  viscous: 20.0                    # N s/m per strut
  coulomb: 8.0                     # N per strut
actuator:                          # the actuator kind (docs/actuators.md): linear direct drives, their
  kind: direct_drive               # friction above, their effects (coulomb ... cable_drag) under truth
truth:                             # effects of the truth plant beyond the model
  seed: 20090401
  coulomb: {enabled: true, sign_smoothing_velocity: 0.0005}   # m/s, sign(v) ~ tanh(v / this)
  leg_spread: {enabled: true, fraction: 0.03}              # masses, COMs, inertias per leg
  stribeck: {enabled: true, static: 12.0, stribeck_velocity: 0.005}   # N, m/s
  force_ripple:
    enabled: true
    components:                    # N amplitude over a period of strut position (m)
      - {amplitude: 3.0, period: 0.020}
      - {amplitude: 1.0, period: 0.010}
  current_loop: {enabled: true, time_constant: 0.0003}     # s, first-order lag
  cardan_friction: {enabled: true, viscous: 0.05}          # N m s/rad per hinge
  cable_drag: {enabled: true, stiffness: 30.0}             # N/m times extension from home
  random_force: {enabled: true, rms: 0.5, bandwidth: 20.0} # N RMS below bandwidth Hz, per strut
sensors:                           # nominal figures (assumed); noise_level scales them
  length_noise_rms: 1.0e-5         # m, Hall sensor, white
  length_quantisation: 1.0e-6      # m
  force_noise_rms: 0.5             # N, force from motor current
  noise_level: 1.0
controller:
  sample_time: 0.001               # s, zero-order hold
  pd:
    kp: 2.0e5                      # N/m
    kd: 1200.0                     # N s/m
    derivative_cutoff_hz: 200.0    # first-order low-pass on the difference of measured length
