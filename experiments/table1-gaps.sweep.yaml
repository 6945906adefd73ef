# Table 1's GAPS columns of tltlc 0.1.2 alone (issue 28): GAPS's defaults and GAPS with our
# settings and each of the paper's three rewards, on specs/paper/, 500 seeds x 10 000
# episodes each, as experiments/table1.sweep.yaml trains them (the same configurations
# under the same names: `make reproduce` trains these runs again beside the others).
# `make table1-gaps` runs it: results/table1-gaps.md and results/table1-gaps.json.
format: tltlc.sweep
version: 1
tasks:
  - {name: paper, spec: ../specs/paper/spec.tltl, world: ../specs/paper/world.yaml}
configs:
  gaps-default-reward: {algo: gaps}  # GAPS's defaults (tltlc train --algo gaps)
  gaps-ours-original+rho: {algo: gaps, reward: original+rho}
  gaps-ours-original+rho+J: {algo: gaps, reward: original+rho+J}
  gaps-ours-original: {algo: gaps, reward: original}
seeds: {count: 500, first: 0}
episodes: 10000
evaluate: {episodes: 100}
report:
  title: "Table 1's GAPS columns with GAPS's defaults (tltlc 0.1.2)"
  text: >-
    The four GAPS configurations of experiments/table1.sweep.yaml that tltlc 0.1.2 changed
    or added, 500 seeds x 10 000 episodes on specs/paper/: GAPS's defaults
    (`gaps-default-reward`, `tltlc train --algo gaps`: the default recipe's reward, lambda
    0, a step cost of 1, the mean baseline, the own services observed) and GAPS with those
    settings and each of the paper's three rewards (`gaps-ours-*`: without the togo term
    lambda 1 and no step cost, so the paper's GAPS with the mean baseline, the own services
    observed and M = 1). The paper's columns are results/table1.md's.
  reference:
    name: "the paper (Table 1), its GAPS with the same reward"
    values: {gaps-ours-original+rho: 0.684, gaps-ours-original+rho+J: 0.830,
             gaps-ours-original: 0.702}
  compare:
    - [gaps-ours-original+rho+J, gaps-ours-original]   # the effect of shaping (the paper: +12.8)
    - [gaps-default-reward, gaps-ours-original+rho+J]
