# 6x6 grid, vertex id = row * 6 + col. Two hazard cells (14, 15) sit on r1's straight
# route to a; the spec forbids entering them, so r1 goes round (2 steps more).
#
#  0  1  2  3  4  5r2
#  6  7  8  9 10 11
# r1  b  H  H  a 17
# 18 19 20 21 22 23
# 24 25 26 27 28 29
#  c 31 32 33 34 35
format: tltlc.world
version: 1
name: sequence-hazard
graph:
  grid: {rows: 6, cols: 6}
requests:
  a: {at: [16]}
  b: {at: [13]}
  c: {at: [30]}
agents:
  r1: {start: 12, services: [a, c]}
  r2: {start: 5, services: [b]}
horizon: 40
actions: neighbors
constants: {go: 0.5, do: 1.0}
