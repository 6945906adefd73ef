"""The learner protocol, and the one place that turns a configuration into a learner.

A learner trains ``S`` seeds x ``n`` agents on one vectorized environment, in rounds: each
round, :meth:`Learner.rollout` plays ``episodes_per_round`` episodes per seed, drawing
``uniforms_per_step`` uniforms per agent and step from ``u``, then :meth:`Learner.update`
learns from them. Everything else the training loop needs is here too: the learner's state
(:meth:`Learner.checkpoint_arrays`, :meth:`Learner.load`), which of its arrays are one per
run rather than one per seed (``shared_keys``: they are not split between seed ranges), and
whether it changes its parameters while acting (``online``: then an interrupted round has
no consistent state).

Each learner is one module of :mod:`tltlc.learn.algos` with its settings (its ``Config``)
and its :class:`~tltlc.learn.algos.base.Algorithm`, which builds it
(:func:`make_learner`).
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from .config import TrainConfig


class Learner(Protocol):
    name: str
    online: bool
    uniforms_per_step: int
    episodes_per_round: int
    shared_keys: tuple[str, ...]

    def rollout(self, env: Any, u: np.ndarray) -> int:
        """Play one round (``u [H, uniforms_per_step, columns]``); returns its step count."""

    def update(self, T: int) -> None:
        """Learn from the round just played (``T`` steps)."""

    def episode_stats(self, env: Any, T: int, entropy: bool = True
                      ) -> dict[str, np.ndarray]:
        """After :meth:`update`: the diagnostics of the round's episodes for curves.npz
        (``shaped_return``, ``entropy`` (may be left out unless ``entropy``), ``loss``;
        each ``[S, episodes_per_round]`` or ``[S]``), read from what the round recorded;
        never changes a parameter."""

    def arrays(self) -> dict[str, np.ndarray]:
        """The policy (``policy.npz``): copies, per seed first where not shared."""

    def checkpoint_arrays(self) -> dict[str, np.ndarray]:
        """Everything needed to continue bit for bit (``checkpoint.npz``): copies."""

    def load(self, arrays: dict[str, np.ndarray]) -> None:
        """Continue from :meth:`checkpoint_arrays` of a learner with the same settings."""

    def attach(self, env: Any) -> None:
        """The environment the learner may roll out on outside a round (PPO's final greedy
        selection); called once the learner is built or restored."""


def episodes_per_round(cfg: TrainConfig) -> int:
    """Episodes per seed that the learner of ``cfg`` plays between two updates."""
    return int(cfg.algorithm.rounds(cfg))


def make_learner(cfg: TrainConfig, num_actions: np.ndarray, num_vertices: int, horizon: int,
                 final: np.ndarray, period: int = 0) -> Learner:
    """The learner of ``cfg`` for its seeds (``num_vertices``: the number of observations;
    ``period``: with a clock in them, the observations per step, else 0)."""
    return cfg.algorithm.build(cfg, num_actions, num_vertices, horizon, final, period)
