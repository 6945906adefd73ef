"""Reports over a compiled task: ``tltlc plan`` and ``tltlc check``.

- :mod:`tltlc.analysis.plan`: the team plan as a table;
- :mod:`tltlc.analysis.check`: the findings (unsatisfiable, unrealizable, vacuous, ...);
- :mod:`tltlc.analysis.equivalence`: language equality of automata, alone and in a world;
- :mod:`tltlc.analysis.traces`: sampled world trajectories and prefix verdicts (the screen);
- :mod:`tltlc.analysis.report`: the findings as text, JSON or GitHub annotations.
"""
