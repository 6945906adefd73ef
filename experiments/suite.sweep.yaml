# The task suite (`make suite`, docs/learning.md "The task suite"): the default recipe,
# the paper's GAPS setting and the former recipe on the ten tasks of specs/suite/suite.json,
# the same seeds and episodes for every task. Run from the repository root:
#
#   tltlc sweep experiments/suite.sweep.yaml            # -> build/suite/
#   tltlc sweep experiments/suite.sweep.yaml --resume   # after a Ctrl-C
#
# The configurations are those of experiments/suite.py (PAPER_GAPS and FORMER_RECIPE of
# experiments/table1.py), and so are the run folders: `--resume` reuses the finished runs
# that `experiments/suite.py` left in build/suite/.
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
    algo: gaps
    memory: 10
    alpha: 0.01
    gamma: 0.995
    tau: 1.0
    observation: vertex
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
