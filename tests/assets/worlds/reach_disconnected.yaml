# malformed world: reach_disconnected
# r1 may use 0, 1 and 3 only, so it can never get from 1 to its request at 3
format: tltlc.world
version: 1
graph:
  grid: {rows: 1, cols: 5}
requests:
  s1:
    at: [3]
agents:
  r1: {start: 1, services: [s1], reach: [0, 1, 3]}
horizon: 20
