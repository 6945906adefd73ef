# twelve-robots: 24x24 grid, vertex id = row * 24 + col (row 0 on top).
# Six rack blocks of 2x6 blocked cells; a cold room (*) in the top middle that robots
# r1 to r4 must not enter; two hazard strips (~) nobody may enter.
#
#      012345678901234567890123
#    0 A.........*G**.........C   0..23
#    1 ..........****...c......   24..47
#    2 .....d...a****..........   48..71
#    3 ............g...........   72..95
#    4 D...............b...J...   96..119
#    5 ...######......######...   120..143
#    6 ...######......######...   144..167
#    7 ........................   168..191
#    8 .e..........h.....j...B.   192..215
#    9 ..........~~~~..........   216..239
#   10 ........................   240..263
#   11 ...######......######...   264..287
#   12 E..######......######..I   288..311
#   13 ........................   312..335
#   14 ..f.......~~~~..........   336..359
#   15 .......................i   360..383
#   16 ............H...........   384..407
#   17 ...######......######...   408..431
#   18 ...######......######...   432..455
#   19 ...................L....   456..479
#   20 ......F.................   480..503
#   21 .........l..............   504..527
#   22 ........................   528..551
#   23 K...........k...........   552..575
#
# '#' blocked; A = r1's start, B = r2's start, C = r3's start, D = r4's start, E = r5's start, F = r6's start, G = r7's start, H = r8's start, I = r9's start, J = r10's start, K = r11's start, L = r12's start;
# a = part1, b = bench1, c = part2, d = bench2, e = part3, f = bench3, g = part4, h = bench4, i = part5, j = bench5, k = part6, l = bench6; * = zone cold, ~ = zone hazard.
format: tltlc.world
version: 1
name: twelve-robots
graph:
  grid: {rows: 24, cols: 24}
  blocked: [123, 124, 125, 126, 127, 128, 135, 136, 137, 138, 139, 140, 147, 148, 149, 150, 151, 152, 159, 160, 161, 162, 163, 164, 267, 268, 269, 270, 271, 272, 279, 280, 281, 282, 283, 284, 291, 292, 293, 294, 295, 296, 303, 304, 305, 306, 307, 308, 411, 412, 413, 414, 415, 416, 423, 424, 425, 426, 427, 428, 435, 436, 437, 438, 439, 440, 447, 448, 449, 450, 451, 452]
requests:
  part1: {at: [57]}
  bench1: {at: [112], serve: all}
  part2: {at: [41]}
  bench2: {at: [53], serve: all}
  part3: {at: [193]}
  bench3: {at: [338], serve: all}
  part4: {at: [84]}
  bench4: {at: [204], serve: all}
  part5: {at: [383]}
  bench5: {at: [210], serve: all}
  part6: {at: [564]}
  bench6: {at: [513], serve: all}
agents:
  r1: {start: 0, services: [part1, bench1]}
  r2: {start: 214, services: [bench1]}
  r3: {start: 23, services: [part2, bench2]}
  r4: {start: 96, services: [bench2]}
  r5: {start: 288, services: [part3, bench3]}
  r6: {start: 486, services: [bench3]}
  r7: {start: 11, services: [part4, bench4]}
  r8: {start: 396, services: [bench4]}
  r9: {start: 311, services: [part5, bench5]}
  r10: {start: 116, services: [bench5]}
  r11: {start: 552, services: [part6, bench6]}
  r12: {start: 475, services: [bench6]}
zones:
  cold: [10, 11, 12, 13, 34, 35, 36, 37, 58, 59, 60, 61]
  hazard: [226, 227, 228, 229, 346, 347, 348, 349]
horizon: 60
actions: neighbors
constants: {go: 0.5, do: 1.0}
