# The learning square of docs/ilc-studies.md: side 0.28 m at z = 0.65 m, each edge a rest-to-rest
# quintic move of 0.6 s, 0.15 s dwell at the corners, one lap. Paths are relative to this file.
machine: ../machines/palida.yaml
output: ../../campaign/square.h5
trajectory:
  kind: square
  centre: [0.0, 0.0, 0.65]   # m
  side: 0.28                 # m
  edge_time: 0.6             # s
  dwell_time: 0.15           # s
  laps: 1
