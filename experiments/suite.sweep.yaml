# The task suite (`make suite`, docs/learning.md "The task suite"): the default recipe,
# the paper's GAPS setting and the former recipe on the ten tasks of specs/suite/suite.json,
# the same seeds and episodes for every task. Run from the repository root:
#
#   tltlc sweep experiments/suite.sweep.yaml --allow-outside            # -> build/suite/
#   tltlc sweep experiments/suite.sweep.yaml --allow-outside --resume   # after a Ctrl-C
#
# `make suite` runs it and copies its summary to results/suite.md and results/suite.json.
# gaps-paper and ppo-former are the gaps-original+rho+J and ppo-former configurations of
# experiments/table1.sweep.yaml.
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
  ppo-default: {}                 # tltlc train's defaults: the default recipe
  gaps-paper:                     # the paper's setting (Section 5)
    preset: paper
    reward: original+rho+J
  ppo-former:                     # the default recipe before this one
    algo: ppo
    reward: original+phi
    observation: vertex
    memory: 4
    ppo_advantage: mc
    ppo_lazy: false
    ppo_lr: 0.01
seeds: {count: 64, first: 0}
episodes: 10000
evaluate: {episodes: 100}
report:
  title: "The task suite: the default recipe, the former one and the paper's GAPS"
  text: >-
    Ten tasks of the kinds users write (specs/suite/, each with its planner optimum in
    specs/suite/suite.json), the same seeds and episode budget for every task, no per-task
    tuning: the default recipe (`ppo-default`, `tltlc train` without learner settings), the
    paper's GAPS setting (`gaps-paper`) and the former default recipe (`ppo-former`). The
    target of the default recipe is a Wilson 95 % lower bound of 90 % optimal on every task
    (docs/learning.md, "The task suite").
  target: {config: ppo-default, lower_bound: 0.9}
