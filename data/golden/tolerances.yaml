# Tolerances of the golden campaign: how far a rerun on another machine (another CPU, BLAS kernel,
# numpy SIMD path, numba target or libm variant) may be from the committed artefacts, per quantity.
#
# Two values a (golden) and b (rerun) match when |a - b| <= atol + rtol |a|; the first rule whose
# `units` (the dataset's units attribute) or `paths` (/group/dataset, /group@attribute) match wins.
# Each absolute tolerance is a physical quantity far below anything the campaign resolves (the
# sensors' noise floor is about 8 um, the strut force resolution well above 1 mN) and far above what
# round-off does to it: measured with the golden campaign rerun under OpenBLAS's Prescott kernel,
# numpy's AVX2/AVX-512 dispatch off, numba compiled for a generic CPU and glibc's AVX2/FMA libm
# variants off (tests/test_golden.py does that rerun), the largest differences were 3.2e-9 m
# (platform pose, where sticking friction amplifies round-off), 3.2e-8 m/s, 1.2e-4 m/s^2 (on
# accelerations of 158 m/s^2), 1.5e-9 N, 7e-14 in dimensionless quantities; relative to each
# quantity's magnitude, 8e-7 at most. A planted change of 1 um in one sample is still found.
rtol: 1.0e-6
atol: 1.0e-9
rules:
  - paths: ["/std", "/relative_std"]
    rtol: 1.0e-4
    atol: 1.0e-9
    why: >-
      a parameter's uncertainty is itself an estimate, uncertain by tens of per cent (a Newey-West
      sum over some 70 lags of about 700 blocks); the prewhitening VAR's recolouring amplifies the
      closed loop's 1e-9 differences about a thousandfold (2e-6 relative seen): 1e-4 is 50 x that
      and far below the uncertainty's own
  - paths: ["/covariance"]
    rtol: 1.0e-4
    atol: 1.0e-11
    why: >-
      as the standard deviations; the absolute part, for covariances near zero, is 1e-6 of the
      smallest variance (about 8e-6 in its parameter's units squared)
  - units: ["m", "m, m, m, rad, rad, rad", "rad"]
    atol: 1.0e-7
    why: "0.1 um (0.1 urad): 1/80 of the sensor noise floor, 30 x the largest round-off difference seen"
  - units: ["m/s", "m/s, rad/s", "rad/s"]
    atol: 1.0e-6
    why: "1 um/s: 30 x the largest round-off difference seen in a closed-loop velocity"
  - units: ["m/s^2", "m/s^2, rad/s^2", "rad/s^2"]
    atol: 1.0e-2
    why: "10 mm/s^2 on accelerations of up to 160 m/s^2 (1e-4 of full scale): 80 x the largest seen"
  - units: ["N"]
    atol: 1.0e-6
    why: "1 uN on strut forces of about 100 N"
  - units: ["m^2/Hz"]
    atol: 1.0e-15
    why: "periodograms of errors of about 1e-7 m^2/Hz; 1e-15 is 1e-8 of that"
  - units: ["s"]
    atol: 1.0e-12
    rtol: 0.0
    why: "sample times are a grid: exact but for the last bits of its arithmetic"
