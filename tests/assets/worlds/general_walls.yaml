# malformed world: general_walls (walls only apply to grids)
format: tltlc.world
version: 1
graph:
  vertices: [hall, kitchen]
  edges: [[hall, kitchen]]
  walls: [[hall, kitchen]]
requests:
  fetch: {at: [kitchen]}
agents:
  r1: {start: hall, services: [fetch]}
horizon: 20
