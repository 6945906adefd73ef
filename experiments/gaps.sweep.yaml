# GAPS's sensitivity study on the paper's task (issue 28, `make gaps-study`, docs/learning.md
# "GAPS's defaults"): one setting changed at a time around two centres, the paper's GAPS
# (`preset: paper`, reward original+rho+J) and GAPS's defaults (`algo: gaps`: the default
# recipe's reward original+togo, lambda 0, a step cost of 1, the mean baseline, the own
# services observed, the local dead value), 64 seeds x 10 000 episodes each. Run from the
# repository root:
#
#   tltlc sweep experiments/gaps.sweep.yaml --allow-outside --out build/gaps  # -> build/gaps/paper/<config>/
#
# `make gaps-study` runs it with experiments/gaps-suite.sweep.yaml and
# experiments/gaps-fresh.sweep.yaml and writes results/gaps.md (experiments/gaps_study.py).
format: tltlc.sweep
version: 1
tasks:
  - {name: paper, spec: ../specs/paper/spec.tltl, world: ../specs/paper/world.yaml}
configs:
  # around the paper's GAPS (Sec. 5): alpha 0.01, C 1, no baseline, gamma 0.995, M 10
  paper: {preset: paper}
  paper-original: {preset: paper, reward: original}
  paper-original+rho: {preset: paper, reward: original+rho}
  paper-alpha0.1: {preset: paper, alpha: 0.1}
  paper-alpha1: {preset: paper, alpha: 1.0}
  paper-C100: {preset: paper, C: 100.0}
  paper-mean-baseline: {preset: paper, gaps_baseline: mean}
  paper-undiscounted: {preset: paper, gamma: 1.0}
  # around GAPS's defaults: alpha 0.01, C 1, lambda 0, the mean baseline, gamma 0.995, M 1
  defaults: {algo: gaps}
  defaults-lambda1: {algo: gaps, gaps_lambda: 1.0}          # the Monte-Carlo return
  defaults-lambda0.5: {algo: gaps, gaps_lambda: 0.5}
  defaults-alpha0.1: {algo: gaps, alpha: 0.1}
  defaults-alpha1: {algo: gaps, alpha: 1.0}
  defaults-C100: {algo: gaps, C: 100.0}
  defaults-no-baseline: {algo: gaps, gaps_baseline: none}
  defaults-observation-baseline: {algo: gaps, gaps_baseline: observation}
  defaults-no-step-cost: {algo: gaps, gaps_step_cost: 0.0}
  defaults-undiscounted: {algo: gaps, gamma: 1.0}
  defaults-M4: {algo: gaps, memory: 4}
  defaults-M10: {algo: gaps, memory: 10}
  defaults-clock: {algo: gaps, observation: vertex+services+clock}
  defaults-dead-start: {algo: gaps, togo_dead: start}
  defaults-lambda1-dead-start: {algo: gaps, gaps_lambda: 1.0, togo_dead: start}
  defaults+rho+J: {algo: gaps, reward: original+togo+rho+J}  # the paper's terms on ours
  # GAPS's defaults with each of the paper's three rewards (without the togo term they
  # resolve to lambda 1 and no step cost: the paper's GAPS with the mean baseline, the own
  # services observed and M = 1)
  defaults-original+rho+J: {algo: gaps, reward: original+rho+J}
  defaults-original+rho: {algo: gaps, reward: original+rho}
  defaults-original: {algo: gaps, reward: original}
seeds: {count: 64, first: 0}
episodes: 10000
evaluate: {episodes: 100}
report:
  title: "GAPS on the paper's task: the paper's settings, GAPS's defaults, one change at a time"
  text: >-
    The paper's GAPS (`preset: paper`: M = 10, alpha = 0.01, gamma = 0.995, tau = 1, C = 1,
    the vertex observed, no baseline, no step cost) and GAPS's defaults (`tltlc train --algo
    gaps`: the default recipe's reward `original+togo`, lambda 0 (the time-to-go potential
    as the critic), a step cost of 1 per agent and step, the mean baseline, the own services
    observed, M = 1, the local dead value, alpha = 0.01), each with one setting changed, on specs/paper/ (docs/learning.md, "GAPS's
    defaults"). Seeds 0-63, on which the defaults were chosen; experiments/gaps-fresh.sweep.yaml
    confirms them on seeds 1000-1063.
  compare:
    - [defaults, paper]
    - [defaults, defaults-lambda1]
    - [defaults, defaults-no-baseline]
    - [defaults, defaults-no-step-cost]
    - [defaults, defaults-dead-start]
    - [defaults-original+rho+J, defaults-original]   # the paper's question, with our settings
    - [defaults+rho+J, defaults]                     # the paper's terms on top of ours
