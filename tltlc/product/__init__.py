"""The team in the world, read by the automaton: searches over (positions, finished set,
FSPA state).

- :mod:`tltlc.product.dynamics`: action numbering, move/serve tables, finished sets (the
  game's transition function, shared by the searches and the environment);
- :mod:`tltlc.product.search`: the world graph of position tuples, δ as a table, the
  product search;
- :mod:`tltlc.product.plan`: the minimum-makespan team plan;
- :mod:`tltlc.product.reach`: the FSPA states and edges the world can take, and J over
  them (``energy.world.json``).
"""
