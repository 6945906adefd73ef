# 6x6 grid, vertex id = row * 6 + col. A wall below row 2 is open only in column 5.
# r1 starts at 14; t1 (12) is two steps away, t2 (32) and the workbench w (30) are below the
# wall, so the route through t1 is 4 steps longer than the one through t2.
#
#  0  1  2  3  4  5
#  6  7  8  9 10 11
# t1 13 r1 15 16 17
# ----------------- (open at 17-23)
# 18 19 20 21 22 23
# 24 25 26 27 28 29
#  w 31 t2 33 34 35
format: tltlc.world
version: 1
name: disjunction
graph:
  grid: {rows: 6, cols: 6}
  walls: [[12, 18], [13, 19], [14, 20], [15, 21], [16, 22]]
requests:
  t1: {at: [12]}
  t2: {at: [32]}
  w: {at: [30]}
agents:
  r1: {start: 14, services: [t1, t2, w]}
horizon: 40
actions: neighbors
constants: {go: 0.5, do: 1.0}
