# 5x7 grid, vertex id = row * 7 + col. Without the spec's safety constraints the shortest
# routes run along row 2 through 17; with them the robot must go round through row 0 or 4.
#
#  0  1  2  3  4  5  6
#  7  8  9 X1 11 12 13
# r1 r 16 X0 q 19  p
# 21 22 23 X1 25 26 27
# 28 29 30 31 32 33 34
format: tltlc.world
version: 1
name: detour
graph:
  grid: {rows: 5, cols: 7}
requests:
  p: {at: [20]}
  q: {at: [18]}
  r: {at: [15]}
agents:
  r1: {start: 14, services: [p, q, r]}
horizon: 45
actions: neighbors
constants: {go: 0.5, do: 1.0}
