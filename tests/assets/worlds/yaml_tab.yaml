# malformed world: yaml_tab
format: tltlc.world
version: 1
graph:
	grid: {rows: 5, cols: 5}
requests: {}
