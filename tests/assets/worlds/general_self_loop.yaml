# malformed world: general_self_loop
format: tltlc.world
version: 1
graph:
  vertices: [hall, kitchen]
  edges: [[hall, kitchen], [kitchen, kitchen]]
requests:
  fetch: {at: [kitchen]}
agents:
  r1: {start: hall, services: [fetch]}
horizon: 20
