"""The FSPA-augmented POSG (paper, Def. 4.1): team dynamics, rewards, vectorized episodes.

- :mod:`tltlc.product.dynamics` (below this package): action numbering, move/serve tables;
- :mod:`tltlc.game.rewards`: the reward terms (Eqs. 1, 2, 6, robustness, shaping) as tables;
- :mod:`tltlc.game.env`: :class:`~tltlc.game.env.VecEnv` (``B`` episodes as arrays) and
  :class:`~tltlc.game.env.Episode` (one episode, for deployment and rendering).

docs/rewards.md is the contract.
"""

from __future__ import annotations

from ..product.dynamics import GameError, describe_action, num_actions
from .env import Episode, VecEnv
from .rewards import TERMS, parse_reward

__all__ = ["TERMS", "Episode", "GameError", "VecEnv", "describe_action", "num_actions",
           "parse_reward"]
