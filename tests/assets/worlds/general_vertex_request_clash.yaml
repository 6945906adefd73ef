# malformed world: general_vertex_request_clash
format: tltlc.world
version: 1
graph:
  vertices: [hall, kitchen]
  edges: [[hall, kitchen]]
requests:
  kitchen: {at: [kitchen]}
agents:
  r1: {start: hall, services: [kitchen]}
horizon: 20
