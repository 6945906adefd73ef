# malformed world: shared_no_common_vertex
# a 1x5 corridor 0-1-2-3-4; r1 lives in 0..2, r2 in 2..4, but s3 is only at the two ends
format: tltlc.world
version: 1
graph:
  grid: {rows: 1, cols: 5}
requests:
  s1: {at: [0]}
  s2: {at: [4]}
  s3: {at: [0, 4]}
agents:
  r1: {start: 1, services: [s1, s3], reach: [0, 1, 2]}
  r2: {start: 3, services: [s2, s3], reach: [2, 3, 4]}
horizon: 20
