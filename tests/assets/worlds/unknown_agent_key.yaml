# malformed world: unknown_agent_key
format: tltlc.world
version: 1
name: paper-example
graph:
  grid: {rows: 5, cols: 5}
requests:
  s1: {at: [21]}
  s2: {at: [5]}
  s3: {at: [12]}
agents:
  r1: {start: 4, services: [s1, s3], speed: 2}
  r2: {start: 18, services: [s2, s3]}
horizon: 50
