# The paper's Table 1 on specs/paper/ (`make reproduce`, docs/learning.md "Table 1"): the
# four columns with the paper's settings (GAPS: `preset: paper`, M = 10, alpha = 0.01,
# gamma = 0.995, tau = 1; Q-learning: epsilon = 0.1, alpha = 0.1), our default recipe, the
# former one, GAPS's defaults, and GAPS with our settings and each of the paper's three
# rewards, 500 seeds x 10 000 episodes each. Run from the repository root:
#
#   tltlc sweep experiments/table1.sweep.yaml --allow-outside            # -> build/table1/paper/<config>/
#   tltlc sweep experiments/table1.sweep.yaml --allow-outside --resume   # after a Ctrl-C
#
# `make reproduce` runs it and copies its summary to results/table1.md and results/table1.json
# (and draws results/curves.png). experiments/recipes.py reads FORMER_RECIPE and PAPER_GAPS
# from here.
format: tltlc.sweep
version: 1
tasks:
  - {name: paper, spec: ../specs/paper/spec.tltl, world: ../specs/paper/world.yaml}
configs:
  gaps-original+rho:                # the paper: 68.4 %
    {preset: paper, reward: original+rho}
  gaps-original+rho+J:              # the paper: 83.0 %
    {preset: paper, reward: original+rho+J}
  gaps-original:                    # the paper: 70.2 %
    {preset: paper, reward: original}
  qlearning-original+rho+J:         # the paper: 0 %
    {algo: qlearning, reward: original+rho+J, observation: vertex}
  ppo-default: {}                   # tltlc train's defaults: our recipe
  ppo-former:                       # the default recipe before this one
    {algo: ppo, reward: original+phi, observation: vertex, memory: 4, ppo_advantage: mc,
     ppo_lazy: false, ppo_lr: 0.01}
  gaps-default-reward: {algo: gaps}  # GAPS's defaults (tltlc train --algo gaps)
  # GAPS, our settings (GAPS's defaults: the mean baseline, vertex+services, M = 1; without
  # the togo term lambda 1 and no step cost) with each of the paper's three rewards
  gaps-ours-original+rho: {algo: gaps, reward: original+rho}
  gaps-ours-original+rho+J: {algo: gaps, reward: original+rho+J}
  gaps-ours-original: {algo: gaps, reward: original}
seeds: {count: 500, first: 0}
episodes: 10000
evaluate: {episodes: 100}
report:
  title: "Table 1 of Zhang, Liu and Belta (L4DC 2022), reproduced with tltlc"
  text: >-
    The four columns of the paper's Table 1 with the paper's settings (GAPS with M = 10
    memory nodes, alpha = 0.01, gamma = 0.995, tau = 1, C = 1, horizon 50; Q-learning with
    epsilon = 0.1, alpha = 0.1, gamma = 0.995), beside our default recipe (`ppo-default`:
    `tltlc train` without learner settings, docs/learning.md "The default recipe"), the
    former default (`ppo-former`), GAPS's defaults (`gaps-default-reward`: `tltlc train
    --algo gaps`, the default recipe's reward with GAPS's step cost and mean baseline), and
    GAPS with those settings and each of the paper's three rewards (`gaps-ours-*`: does
    r_rho + r_J help GAPS where GAPS learns?). The paper's
    figure is its rate of convergence to the optimal policy; ours is the optimal rate below.
    The paper reports +12.8 points for `original+rho+J` against `original`. Why the paper's
    columns differ from the paper: docs/learning.md, "Table 1". Learning curves:
    results/curves.png.
  reference:
    name: "the paper (Table 1)"
    values: {gaps-original+rho: 0.684, gaps-original+rho+J: 0.830, gaps-original: 0.702,
             qlearning-original+rho+J: 0.0}
  compare:
    - [gaps-original+rho+J, gaps-original]   # the effect of shaping (the paper: +12.8)
    - [ppo-default, gaps-original+rho+J]     # our recipe against the paper's best column
    - [ppo-default, ppo-former]              # against the former default
    - [ppo-default, gaps-default-reward]     # PPO against GAPS's defaults
    - [gaps-ours-original+rho+J, gaps-ours-original]   # shaping where GAPS learns
