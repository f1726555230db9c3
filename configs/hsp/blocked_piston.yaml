# The HSP's blocked-piston leakage test (docs/hsp.md, Actuator identification):
# `pkmctl blocked-piston-test configs/hsp/blocked_piston.yaml -o hsp_blocked.h5`. Every piston
# clamped in mid stroke, every valve stepped through small openings, each held 0.6 s (the chambers
# settle in about 0.4 s). With the piston still, the valve's flow only compresses the oil and feeds
# the leakage: the test identifies the null leakage x_0 and the internal leakage C_i, which normal
# motion cannot separate (and the bulk modulus again). Chamber pressures stay about 25 bar from
# supply and tank pressure (closer, the unmeasured supply ripple biased the leakage by 5 %).
machine: ../machines/hsp.yaml
test:
  openings: [0.0, 0.003, 0.008, 0.015, 0.0, -0.003, -0.008, -0.015, 0.0]
  step_time: 0.6      # s
  piston: 0.0         # m from mid stroke
  seed: 0
