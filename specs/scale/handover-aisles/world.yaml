# handover-aisles: 20x20 grid, vertex id = row * 20 + col (row 0 on top).
# Three rack rows (rows 4, 9, 14; columns 2-8 and 11-17 blocked); walls between
# columns 9 and 10 in rows 5-8 and 15-18.
#
#      01234567890123456789
#    0 A..............d...E   0..19
#    1 ................j...   20..39
#    2 ......a.............   40..59
#    3 .........c.F........   60..79
#    4 ..#######..#######..   80..99
#    5 ..............k.....   100..119
#    6 .......b............   120..139
#    7 .B................i.   140..159
#    8 ..........l.........   160..179
#    9 ..#######..#######..   180..199
#   10 .......p...........D   200..219
#   11 ....................   220..239
#   12 ..m.........f.......   240..259
#   13 ........H...........   260..279
#   14 ..#######..#######..   280..299
#   15 ...o......g.........   300..319
#   16 .............e......   320..339
#   17 ......n.............   340..359
#   18 ....................   360..379
#   19 G...h..............C   380..399
#
# '#' blocked; A = r1's start, B = r2's start, C = r3's start, D = r4's start, E = r5's start, F = r6's start, G = r7's start, H = r8's start;
# a = a1, b = b1, c = meet1, d = drop1, e = a2, f = b2, g = meet2, h = drop2, i = a3, j = b3, k = meet3, l = drop3, m = a4, n = b4, o = meet4, p = drop4.
# Walls (edges removed) are not drawn: see `walls`.
format: tltlc.world
version: 1
name: handover-aisles
graph:
  grid: {rows: 20, cols: 20}
  walls: [[109, 110], [129, 130], [149, 150], [169, 170], [309, 310], [329, 330], [349, 350], [369, 370]]
  blocked: [82, 83, 84, 85, 86, 87, 88, 91, 92, 93, 94, 95, 96, 97, 182, 183, 184, 185, 186, 187, 188, 191, 192, 193, 194, 195, 196, 197, 282, 283, 284, 285, 286, 287, 288, 291, 292, 293, 294, 295, 296, 297]
requests:
  a1: {at: [46]}
  b1: {at: [127]}
  meet1: {at: [69], serve: all}
  drop1: {at: [15]}
  a2: {at: [333]}
  b2: {at: [252]}
  meet2: {at: [310], serve: all}
  drop2: {at: [384]}
  a3: {at: [158]}
  b3: {at: [36]}
  meet3: {at: [114], serve: all}
  drop3: {at: [170]}
  a4: {at: [242]}
  b4: {at: [346]}
  meet4: {at: [303], serve: all}
  drop4: {at: [207]}
agents:
  r1: {start: 0, services: [a1, meet1, drop1]}
  r2: {start: 141, services: [b1, meet1]}
  r3: {start: 399, services: [a2, meet2, drop2]}
  r4: {start: 219, services: [b2, meet2]}
  r5: {start: 19, services: [a3, meet3, drop3]}
  r6: {start: 71, services: [b3, meet3]}
  r7: {start: 380, services: [a4, meet4, drop4]}
  r8: {start: 268, services: [b4, meet4]}
horizon: 80
actions: neighbors
constants: {go: 0.5, do: 1.0}
