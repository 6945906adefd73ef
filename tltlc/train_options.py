"""The options of `tltlc train`: generated from the settings' declarations by
`make generate` (tltlc/learn/generate.py); do not edit. The command line reads
this module, not the learners (they load numpy)."""

ALGOS = ('ppo', 'gaps', 'qlearning')

# (setting, flag, type, default as --help shows it, help, minimum, completion)
OPTIONS = (
    ('algo', '--algo', 'str', 'ppo', 'ppo, gaps or qlearning.', None, 'algo'),
    ('episodes', '--episodes', 'int', '10000', 'Training episodes per seed.', 1, None),
    ('seeds', '--seeds', 'int', '1', 'How many seeds.', 1, None),
    ('seed', '--seed', 'int', '0', 'The first seed.', 0, None),
    ('reward',
     '--reward',
     'str',
     'original+togo',
     'A sum of terms, e.g. original+rho+J.',
     None,
     'reward'),
    ('togo',
     '--togo',
     'str',
     'auto',
     'The time-to-go of the togo reward: auto (exact where its table fits, else the bound), exact '
     'or bound.',
     None,
     None),
    ('togo_share',
     '--togo-share',
     'str',
     'agent',
     "With the bound: agent (each agent's own bound as its potential) or team (one potential).",
     None,
     None),
    ('observation',
     '--observation',
     'str',
     'auto',
     "What each agent observes: vertex (the paper's), plus +services (its own finished services) "
     'and/or +clock (the step; clock/c: in units of c steps); auto: vertex+services+clock where '
     'its policy tables are small enough, else a coarser clock.',
     None,
     'observation'),
    ('memory', '--memory', 'int', '1', 'Memory nodes M of the policy graphs (ppo, gaps).', 1, None),
    ('tau',
     '--tau',
     'float',
     '1.0',
     'Boltzmann temperature of the policy graphs (PPO: at the start) (ppo, gaps).',
     None,
     None),
    ('gamma', '--gamma', 'float', '0.995', 'Discount factor (ppo, gaps).', None, None),
    ('ppo_lr', '--lr', 'float', '0.02', "PPO's Adam step size, ppo_lr (ppo only).", None, None),
    ('step_cost',
     '--step-cost',
     'float',
     '0.2',
     "PPO's cost per agent and step played (ppo only).",
     None,
     None),
    ('alpha', '--alpha', 'float', '0.01', 'GAPS learning rate (gaps only).', None, None),
)
