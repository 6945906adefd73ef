# malformed world: missing_start
format: tltlc.world
version: 1
graph:
  grid: {rows: 5, cols: 5}
requests:
  s1: {at: [21]}
agents:
  r1:
    services: [s1]
    reach: [21, 22]
horizon: 50
