# malformed world: grid_and_vertices
format: tltlc.world
version: 1
graph:
  grid: {rows: 2, cols: 2}
  vertices: [a, b]
requests:
  s1: {at: [3]}
agents:
  r1: {start: 0, services: [s1]}
horizon: 20
