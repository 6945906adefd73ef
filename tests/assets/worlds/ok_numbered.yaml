# A valid general graph whose vertices are numbers: the path 10 - 20 - 30 and an isolated 40.
format: tltlc.world
version: 1
graph:
  vertices: [10, 20, 30, 40]
  edges: [[10, 20], [30, 20]]
requests:
  s1: {at: [30]}
agents:
  r1: {start: 10, services: [s1]}
  r2: {start: 40, services: []}
horizon: 5
