# malformed world: not_mapping
- format: tltlc.world
- version: 1
