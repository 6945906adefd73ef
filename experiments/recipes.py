"""Named training settings that scripts share, read from the sweep file that defines them
(experiments/table1.sweep.yaml), so that each recipe is written down once.

- ``FORMER_RECIPE``: the default recipe before the time-to-go potential and the services +
  clock observation (docs/learning.md, "The former recipe"): PPO, ``original+phi``, the
  vertex observed, M = 4, Monte-Carlo advantages, dense Adam at 0.01;
- ``PAPER_GAPS``: the paper's GAPS settings (Section 5), without the reward: ``preset:
  paper`` (docs/learning.md, "Presets").
"""

from __future__ import annotations

from pathlib import Path

from tltlc.sweep.spec import load_sweep

TABLE1 = Path(__file__).resolve().parent / "table1.sweep.yaml"


def configs(path: Path = TABLE1) -> dict[str, dict]:
    """The configurations of a sweep file, name -> settings."""
    return {c.name: dict(c.settings) for c in load_sweep(path).configs}


_TABLE1 = configs()
FORMER_RECIPE = _TABLE1["ppo-former"]
PAPER_GAPS = {k: v for k, v in _TABLE1["gaps-original"].items() if k != "reward"}  # preset
