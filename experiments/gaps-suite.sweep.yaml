# GAPS's defaults on the task suite (issue 28, `make gaps-study`, docs/learning.md "GAPS's
# defaults"): `tltlc train --algo gaps` on the ten tasks of specs/suite/suite.json, seeds
# 0-63 x 10 000 episodes, as experiments/suite.sweep.yaml trains its configurations (whose
# `gaps-paper` column, the paper's GAPS, results/suite.md holds: 0/64 on every task).
format: tltlc.sweep
version: 1
tasks:
  - {name: paper, spec: ../specs/suite/paper/spec.tltl, world: ../specs/suite/paper/world.yaml}
  - {name: paper-moved, spec: ../specs/suite/paper-moved/spec.tltl, world: ../specs/suite/paper-moved/world.yaml}
  - {name: sequence-hazard, spec: ../specs/suite/sequence-hazard/spec.tltl, world: ../specs/suite/sequence-hazard/world.yaml}
  - {name: detour, spec: ../specs/suite/detour/spec.tltl, world: ../specs/suite/detour/world.yaml}
  - {name: three-shared, spec: ../specs/suite/three-shared/spec.tltl, world: ../specs/suite/three-shared/world.yaml}
  - {name: handover, spec: ../specs/suite/handover/spec.tltl, world: ../specs/suite/handover/world.yaml}
  - {name: disjunction, spec: ../specs/suite/disjunction/spec.tltl, world: ../specs/suite/disjunction/world.yaml}
  - {name: four-robots, spec: ../specs/suite/four-robots/spec.tltl, world: ../specs/suite/four-robots/world.yaml}
  - {name: warehouse, spec: ../specs/suite/warehouse/spec.tltl, world: ../specs/suite/warehouse/world.yaml}
  - {name: two-vertex-request, spec: ../specs/suite/two-vertex-request/spec.tltl, world: ../specs/suite/two-vertex-request/world.yaml}
configs:
  gaps-defaults: {algo: gaps}
seeds: {count: 64, first: 0}
episodes: 10000
evaluate: {episodes: 100}
report:
  title: "GAPS's defaults on the task suite"
  text: >-
    `tltlc train --algo gaps` with no other setting (the default recipe's reward, a step
    cost of 1, the mean baseline, the own services observed, M = 1, alpha = 0.01; docs/
    learning.md, "GAPS's defaults") on the ten tasks of specs/suite/, seeds 0-63 x 10 000
    episodes. The paper's GAPS on the same tasks and seeds is results/suite.md's
    `gaps-paper` column: 0/64 optimal on every task.
