# malformed world: recursive_alias
format: tltlc.world
version: 1
graph: &g
  grid: *g
requests: {}
agents: {}
horizon: 5
