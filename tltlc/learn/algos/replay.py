"""The plan as a policy (docs/learning.md, "The plan as a policy"): ``tltlc plan ... --out
RUN`` writes a run folder whose policy replays each robot's part of the minimum-makespan
plan by the clock. It is a valid distributed policy: each robot reads only the step (its
memory node is the step number) and never its teammates, so ``tltlc evaluate``, ``tltlc
render world --run`` and the PettingZoo adapter take it like a trained run. Nothing trains
it: ``tltlc train --algo replay`` is refused.

Its policy.npz holds ``replay_action [S, n, H, V]``: agent ``i``'s action at step ``t``,
the same for every observation; the deployed controllers are policy graphs with ``M = H``
memory nodes, node ``t`` at step ``t`` (docs/formats.md). Past the plan's last step the
action is ε. In a stochastic world the same replay is open loop: a robot that slipped goes
on with the plan as if it had not, which is what evaluating it measures.

How it grows: ``S · n · H · V`` actions; nothing else."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ...errors import TltlcError
from ...schema import Array
from ..policy_graph import Controllers
from .base import Algorithm, register


@dataclass(frozen=True)
class ReplayConfig:
    """The plan replay has no settings of its own."""

    name: ClassVar[str] = "replay"


class ReplayAlgorithm(Algorithm):
    name = "replay"
    title = "the plan replay"
    Config = ReplayConfig
    prefix = "replay_"
    policy_members = {"replay_action": Array("iu", "SnHV")}
    clock = False
    trainable = False

    def build(self, cfg, num_actions, num_observations, horizon, final, period):
        raise TltlcError("the plan replay is not trained: `tltlc plan SPEC --world W --out RUN` "
                         "writes it", hint="train another learner (--algo ppo, gaps or "
                         "qlearning)")

    def discount(self, cfg) -> float:
        return 1.0

    def controllers(self, policy: dict[str, np.ndarray]) -> Controllers:
        return replay_controllers(np.asarray(policy["replay_action"], dtype=np.int64),
                                  int(np.max(policy["num_actions"])))

    def memory_parts(self, cfg, sizes):
        return []


def replay_controllers(actions: np.ndarray, A: int) -> Controllers:
    """Deterministic policy graphs from ``actions [S, n, H, V]``: node ``t`` at step ``t``
    (node ``t + 1`` next, the last node stays), its action ``actions[..., t, o]``."""
    S, n, H, V = actions.shape
    nxt = np.minimum(np.arange(H) + 1, H - 1)
    greedy_node = np.broadcast_to(nxt[None, None, :, None], (S, n, H, V)).copy()
    action_probs = (np.arange(A) == actions[..., None]).astype(np.float64)
    node_probs = (np.arange(H) == greedy_node[..., None]).astype(np.float64)
    return Controllers(action_probs, node_probs, actions, greedy_node)


ALGORITHM = register(ReplayAlgorithm())
