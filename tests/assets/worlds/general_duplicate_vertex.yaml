# malformed world: general_duplicate_vertex
format: tltlc.world
version: 1
graph:
  vertices:
    - hall
    - kitchen
    - hall
  edges: [[hall, kitchen]]
requests:
  fetch: {at: [kitchen]}
agents:
  r1: {start: hall, services: [fetch]}
horizon: 20
