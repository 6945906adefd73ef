# malformed world: general_unknown_vertex
format: tltlc.world
version: 1
graph:
  vertices: [hall, kitchen, lab, dock]
  edges:
    - [hall, kitchen]
    - [kitchen, lab]
    - [lab, dock]
requests:
  fetch:
    at: [kitchen, labb]
agents:
  r1: {start: hall, services: [fetch]}
horizon: 20
