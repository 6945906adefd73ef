# The paper's Table 1 on specs/paper/ (`make reproduce`, docs/learning.md "Table 1"): the
# four columns with the paper's settings (GAPS: M = 10, alpha = 0.01, gamma = 0.995, tau = 1;
# Q-learning: epsilon = 0.1, alpha = 0.1), our default recipe, the former one, and GAPS with
# the default recipe's reward and memory. The configurations of experiments/table1.py
# (CONFIGS), 500 seeds x 10 000 episodes each. Run from the repository root:
#
#   tltlc sweep experiments/table1.sweep.yaml            # -> build/table1/paper/<config>/
#   tltlc sweep experiments/table1.sweep.yaml --resume   # after a Ctrl-C
format: tltlc.sweep
version: 1
tasks:
  - {name: paper, spec: ../specs/paper/spec.tltl, world: ../specs/paper/world.yaml}
configs:
  gaps-original+rho:                # the paper: 68.4 %
    {algo: gaps, memory: 10, alpha: 0.01, gamma: 0.995, tau: 1.0, observation: vertex,
     reward: original+rho}
  gaps-original+rho+J:              # the paper: 83.0 %
    {algo: gaps, memory: 10, alpha: 0.01, gamma: 0.995, tau: 1.0, observation: vertex,
     reward: original+rho+J}
  gaps-original:                    # the paper: 70.2 %
    {algo: gaps, memory: 10, alpha: 0.01, gamma: 0.995, tau: 1.0, observation: vertex,
     reward: original}
  qlearning-original+rho+J:         # the paper: 0 %
    {algo: qlearning, reward: original+rho+J, observation: vertex}
  ppo-default: {}                   # tltlc train's defaults: our recipe
  ppo-former:                       # the default recipe before this one
    {algo: ppo, reward: original+phi, observation: vertex, memory: 4, ppo_advantage: mc,
     ppo_lazy: false, ppo_lr: 0.01}
  gaps-default-reward: {algo: gaps}  # GAPS with our recipe's reward and memory size
seeds: {count: 500, first: 0}
episodes: 10000
evaluate: {episodes: 100}
