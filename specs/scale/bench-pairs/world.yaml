# bench-pairs: 12x12 grid, vertex id = row * 12 + col (row 0 on top).
# Two shelf rows of 8 blocked cells each (rows 3 and 8), gaps in columns 0, 1/5-6, 11.
#
#      012345678901
#    0 A....e.....C   0..11
#    1 ..........a.   12..23
#    2 ............   24..35
#    3 ..####.####.   36..47
#    4 ............   48..59
#    5 ..........d.   60..71
#    6 E.....b.....   72..83
#    7 ............   84..95
#    8 .####..####.   96..107
#    9 ............   108..119
#   10 ..f.....c...   120..131
#   11 B....F.....D   132..143
#
# '#' blocked; A = r1's start, B = r2's start, C = r3's start, D = r4's start, E = r5's start, F = r6's start;
# a = part1, b = bench1, c = part2, d = bench2, e = part3, f = bench3.
format: tltlc.world
version: 1
name: bench-pairs
graph:
  grid: {rows: 12, cols: 12}
  blocked: [38, 39, 40, 41, 43, 44, 45, 46, 97, 98, 99, 100, 103, 104, 105, 106]
requests:
  part1: {at: [22]}
  bench1: {at: [78], serve: all}
  part2: {at: [128]}
  bench2: {at: [70], serve: all}
  part3: {at: [5]}
  bench3: {at: [122], serve: all}
agents:
  r1: {start: 0, services: [part1, bench1]}
  r2: {start: 132, services: [bench1]}
  r3: {start: 11, services: [part2, bench2]}
  r4: {start: 143, services: [bench2]}
  r5: {start: 72, services: [part3, bench3]}
  r6: {start: 137, services: [bench3]}
horizon: 70
actions: neighbors
constants: {go: 0.5, do: 1.0}
