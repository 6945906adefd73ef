"""The learner protocol, and the one place that turns a configuration into a learner.

A learner trains ``S`` seeds x ``n`` agents on one vectorized environment, in rounds: each
round, :meth:`Learner.rollout` plays ``episodes_per_round`` episodes per seed, drawing
``uniforms_per_step`` uniforms per agent and step from ``u``, then :meth:`Learner.update`
learns from them. Everything else the training loop needs is here too: the learner's state
(:meth:`Learner.checkpoint_arrays`, :meth:`Learner.load`), which of its arrays are one per
run rather than one per seed (``shared_keys``: they are not split between seed ranges), and
whether it changes its parameters while acting (``online``: then an interrupted round has
no consistent state).

Each learner module owns its settings as a frozen dataclass with the only defaults
(:class:`~tltlc.learn.gaps.GapsConfig`, :class:`~tltlc.learn.ppo.PpoConfig`,
:class:`~tltlc.learn.qlearning.QConfig`, and :class:`~tltlc.learn.policy_graph.GraphConfig`
for the policy graphs); :class:`~tltlc.learn.config.TrainConfig` reads its defaults from
them.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from .config import TrainConfig
from .gaps import Gaps
from .ppo import Ppo
from .qlearning import QLearning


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

    @staticmethod
    def rounds(cfg: TrainConfig) -> int:
        """``episodes_per_round`` of the learner ``cfg`` builds, before building it."""


LEARNERS: dict[str, Any] = {"gaps": Gaps, "ppo": Ppo, "qlearning": QLearning}


def episodes_per_round(cfg: TrainConfig) -> int:
    """Episodes per seed that the learner of ``cfg`` plays between two updates."""
    return int(LEARNERS[cfg.algo].rounds(cfg))


def shared_keys(algo: str) -> tuple[str, ...]:
    return tuple(LEARNERS[algo].shared_keys)


def make_learner(cfg: TrainConfig, num_actions: np.ndarray, num_vertices: int, horizon: int,
                 final: np.ndarray, period: int = 0) -> Learner:
    """The learner of ``cfg`` for its ``cfg.seeds`` seeds (``num_vertices``: the number of
    observations; ``period``: with a clock in them, the observations per step, else 0)."""
    n = len(num_actions)
    if cfg.algo == "qlearning":
        return LEARNERS[cfg.algo].build(cfg.seeds, n, num_vertices, num_actions, horizon,
                                        config=cfg.qlearning(), gamma=cfg.q_gamma)
    own = cfg.ppo() if cfg.algo == "ppo" else cfg.gaps()
    return LEARNERS[cfg.algo].build(cfg.seeds, n, num_vertices, num_actions, horizon,
                                    graph=cfg.graph(), config=own, gamma=cfg.gamma,
                                    episodes=cfg.episodes, final=final, period=period,
                                    reward=cfg.reward)
