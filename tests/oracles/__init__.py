"""Every naive or reference implementation that the tests check tltlc against, in one place
(the benchmarks' naive baselines are two of them):

- ``formulas``: random formulas in tltlc's and ltlf2dfa's syntax, a reference LTLf
  evaluator, a DFA comparison;
- ``mona``: LTLf to DFA through MONA (ltlf2dfa), the automaton oracle;
- ``naive_robustness``: TLTL robustness from the quantitative semantics;
- ``naive_env``: the FSPA-POSG one agent, one step at a time (benchmarks/env.py's baseline);
- ``naive_gaps``: GAPS one seed, one step, one agent at a time on ``naive_env``
  (benchmarks/train.py's baseline).

Import them as ``from tests.oracles.naive_env import NaiveEnv`` (pytest puts the repository
root on the import path; the benchmarks do the same). Nothing in ``tltlc`` may import them.
"""
