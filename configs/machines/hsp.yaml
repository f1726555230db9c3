# HSP-like hydraulic hexapod: a vehicle-vibration test stand with hydraulic cylinders.
# ASSUMED, plausible values: NOT published HSP data. The paper states only: hydraulic cylinders of
# 15 kN each, a lightweight platform (over 50 g), valves good for more than 50 Hz, 1 m/s at most
# (valve size), a standard regime of about 10 Hz at about 25 mm, and a decoupled single-axis
# controller per cylinder with the actuator speed as feedforward. Everything else below is assumed
# (docs/hsp.md derives and checks it).
# SI units throughout: m, kg, kg m^2, s, N, N s/m, rad (angles named *_deg in degrees);
# pressures in Pa, ABSOLUTE; p_L = p_A - p_B > 0 pushes the strut out.
name: hsp
description: HSP-like 6-UPS hexapod with hydraulic cylinders (assumed values, not published data)
gravity: 9.81
geometry:
  base_radius: 0.60                # m, cardan centres in z = 0
  base_pair_centres_deg: [0.0, 120.0, 240.0]
  base_pair_spread_deg: 20.0       # a pair's points 10 deg either side of its centre
  platform_radius: 0.40            # m
  platform_pair_centres_deg: [60.0, 180.0, 300.0]
  platform_pair_spread_deg: 20.0
  home_pose: [0.0, 0.0, 0.605, 0.0, 0.0, 0.0]   # struts 0.72 m: the pistons in mid stroke
platform:                          # lightweight platform with its table
  mass: 80.0                       # kg
  com: [0.0, 0.0, 0.05]            # m, platform frame
  inertia: [[4.5, 0.0, 0.0], [0.0, 4.5, 0.0], [0.0, 0.0, 8.0]]   # kg m^2 about the COM
specimen:                          # the load on the table: 0 to 100 kg (25 kg nominal)
  mass: 25.0                       # kg
  com: [0.0, 0.0, 0.15]            # m, platform frame
  inertia: [[0.42, 0.0, 0.0], [0.0, 0.42, 0.0], [0.0, 0.0, 0.67]]   # kg m^2, a 0.4 x 0.4 x 0.2 m block
stator:                            # cylinder body, per leg
  mass: 12.0                       # kg
  com_distance: 0.20               # m from the cardan centre
  inertia: [[0.25, 0.0, 0.0], [0.0, 0.25, 0.0], [0.0, 0.0, 0.01]]
slider:                            # piston and rod, per leg
  mass: 4.0                        # kg
  com_from_tip: 0.30               # m back from the platform joint
  inertia: [[0.09, 0.0, 0.0], [0.0, 0.09, 0.0], [0.0, 0.0, 0.0005]]
limits:
  stroke: [0.62, 0.82]             # m: the cylinders' +-100 mm about 0.72 m
  cardan_max_deg: 50.0             # joint cones
  ball_max_deg: 50.0
  force_max: 15000.0               # N per cylinder (A p_s = 16.1 kN)
  velocity_max: 1.0                # m/s per strut: full opening at the load p_L = p_s / 3 (1.2 m/s at no load)
  acceleration_max: 600.0          # m/s^2 per strut (over 50 g)
  jacobian_condition_max: 100.0
  leg_clearance: 0.10              # m between two legs' axes (cylinders of about 70 mm and a margin)
  platform_box: {x: [-0.10, 0.10], y: [-0.10, 0.10], z: [0.52, 0.69]}   # m, the platform origin
friction:                          # seal friction of the cylinders, also the identification model's
  viscous: 1000.0                  # N s/m
  coulomb: 150.0                   # N, smoothed by truth.coulomb
actuator:
  kind: hydraulic                  # docs/hsp.md, docs/actuators.md
  bore: 0.040                      # m, piston diameter
  rod: 0.025                       # m, double rod: area 7.66 cm^2 on both sides
  half_stroke: 0.100               # m, piston travel either side of mid stroke
  dead_volume: 1.0e-4              # m^3 per chamber (hoses, manifold): 0.1 L
  bulk_modulus: 1.0e9              # Pa, effective (oil, hoses, entrained air)
  bulk_knee_pressure: 5.0e5        # Pa: beta (1 - exp(-(p - p_vapour) / knee))
  vapour_pressure: 6.3e3           # Pa absolute (-0.95 bar gauge): no chamber below it
  supply_pressure: 2.11e7          # Pa absolute (210 bar gauge)
  return_pressure: 3.0e5           # Pa absolute (2 bar gauge in the return line)
  internal_leakage: 2.0e-13        # m^3/(s Pa), across the piston
  valve:
    frequency_hz: 120.0            # second-order spool response
    damping: 0.7
    rated_flow: 5.3e-4             # m^3/s (31.8 L/min) at rated_pressure_drop
    rated_pressure_drop: 7.0e6     # Pa, over both edges (35 bar each)
    linear_below: 1.0e5            # Pa: the orifice's square root made linear below 1 bar
    null_leakage: 0.003            # fraction of full opening on every edge
truth:
  seed: 20090402
  leg_spread: {enabled: true, fraction: 0.03}
  cardan_friction: {enabled: true, viscous: 0.5}             # N m s/rad per hinge
  random_force: {enabled: true, rms: 20.0, bandwidth: 20.0}  # N RMS below 20 Hz, per strut
  coulomb: {enabled: true, sign_smoothing_velocity: 0.001}   # m/s, seal friction sign ~ tanh(v / this)
  valve_frequency_error: {enabled: true, fraction: 0.05}    # true valve 5 % faster than nominal
  bulk_modulus_spread: {enabled: true, fraction: 0.05}      # per cylinder, from the seed
  leakage: {enabled: true}                                   # internal and null leakage above
  supply_ripple: {enabled: true, amplitude: 2.0e5, frequency: 150.0}   # Pa, Hz (pump ripple)
sensors:
  length_noise_rms: 1.0e-6         # m, piston position transducer, white
  length_quantisation: 1.0e-7      # m
  force_noise_rms: 10.8            # N: A (p_A - p_B) read with both transducers' noise
  pressure_noise_rms: 1.0e4        # Pa (0.1 bar) per chamber transducer
  noise_level: 1.0
controller:
  sample_time: 0.0002              # s: 5 kHz
  decoupled:                       # per cylinder (docs/hsp.md, Controller)
    position_gain: 115.0           # 1/s, the position loop's gain
    pressure_gain: 2.0e-8          # per Pa (0.002 per bar) of load pressure, high-passed
    pressure_highpass_hz: 10.0
    delay_samples: 1               # computing delay
    feedforward: full              # none | velocity | full
    flow_linearisation: false
    rate_cutoff_hz: 500.0
safety:                            # the control unit's monitors and controlled stop (docs/safety.md)
  monitors:
    strut_path_error: 3.0e-3       # m, reference minus measured strut length
    platform_position_error: 3.0e-3   # m, strut errors through the reference's inverse Jacobian
    platform_angle_error: 0.01     # rad
    strut_speed: 1.1               # m/s, measured (the valves' 1 m/s and a margin)
    valve_saturation_time: 0.01    # s at full opening without a break
    chamber_pressure: [1.0e6, 2.3e7]   # Pa absolute: 10 bar (cavitation, a vented chamber) to 230 bar
    supply_pressure_min: 1.8e7     # Pa absolute (180 bar: the supply 211 bar, its ripple 2 bar)
  stop:
    deceleration: 20.0             # m/s^2 per strut, from the state at the trip to rest
    dwell: 0.05                    # s at rest
    return_speed: 0.1              # m/s per strut to the home pose
    home_tolerance: 2.0e-3         # m, every measured strut from its home length
    rest_speed: 0.02               # m/s
    time_limit: 1.0                # s from the trip to the machine at rest at home
