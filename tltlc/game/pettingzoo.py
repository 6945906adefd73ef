"""The FSPA-augmented game behind PettingZoo's standard ``ParallelEnv`` API.

An optional extra (``pip install tltlc[pettingzoo]``): PettingZoo and Gymnasium are imported
only when :func:`parallel_env` is called. Each agent observes its own vertex
(``Discrete(|V|)``) and acts in ``Discrete(num_actions(i))`` (moves, ε, then its services,
see docs/rewards.md); ``state()`` is the global state ``[v_1 .. v_n, finished bits.., q]``
and every agent's ``infos`` entry carries the FSPA state ``q`` and the step ``t``.
An episode *terminates* when q enters a final state or the trap, and is *truncated* at the
world's horizon otherwise.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..automata.energy import Energy, energy
from ..automata.fspa import Fspa
from ..task import load_task
from ..world.model import World
from .env import VecEnv
from .rewards import DEFAULT_REWARD


def parallel_env(world: World, fspa: Fspa, reward: str = DEFAULT_REWARD, *,
                 energy_table: Energy | None = None,
                 energy_world: Mapping[int, float | None] | None = None,
                 render_mode: str | None = None, **kwargs: Any) -> Any:
    """A PettingZoo ``ParallelEnv`` for ``world`` and ``fspa``.

    The class is defined inside this function (hence its length): it subclasses PettingZoo's
    ``ParallelEnv``, which exists only where the optional extra is installed."""
    try:
        from gymnasium import spaces
        from pettingzoo import ParallelEnv
    except ImportError as exc:  # pragma: no cover - depends on the install
        from ..errors import TltlcError

        raise TltlcError("the PettingZoo adapter needs the optional extra",
                         hint="pip install 'tltlc[pettingzoo]'") from exc

    class FspaParallelEnv(ParallelEnv):  # type: ignore[misc]
        metadata = {"name": "tltlc_fspa_posg_v0", "render_modes": ["ansi"],
                    "is_parallelizable": True}

        def __init__(self) -> None:
            self.vec = VecEnv(world, fspa, energy_table or energy(fspa), reward, energy_world,
                              **kwargs)
            self.render_mode = render_mode
            self.possible_agents = [a.name for a in world.agents]
            self.agents: list[str] = []
            nv = world.graph.num_vertices
            no = self.vec.num_observations   # the observation codes (VecEnv's observation)
            self._obs_spaces = {a: spaces.Discrete(no) for a in self.possible_agents}
            self._act_spaces = {a: spaces.Discrete(self.vec.num_actions(i))
                                for i, a in enumerate(self.possible_agents)}
            n, r = len(world.agents), len(world.requests)
            self.state_space = spaces.MultiDiscrete([nv] * n + [2] * r + [fspa.num_states])

        def observation_space(self, agent: str) -> Any:
            return self._obs_spaces[agent]

        def action_space(self, agent: str) -> Any:
            return self._act_spaces[agent]

        def _obs(self) -> dict[str, np.int64]:
            codes = self.vec.observe()
            return {a: np.int64(codes[0, i]) for i, a in enumerate(self.possible_agents)
                    if a in self.agents}

        def _infos(self) -> dict[str, dict]:
            q, t = int(self.vec.q[0]), int(self.vec.t[0])
            return {a: {"q": q, "t": t} for a in self.agents}

        def reset(self, seed: int | None = None, options: dict | None = None) -> tuple:
            self.vec.reset([0 if seed is None else int(seed)])
            if seed is not None:
                for i, a in enumerate(self.possible_agents):
                    self._act_spaces[a].seed(int(seed) + i)
                    self._obs_spaces[a].seed(int(seed) + i)
            self.agents = list(self.possible_agents)
            if self.vec.done[0]:  # the very first letter already decided the task
                self.agents = []
            return self._obs(), self._infos()

        def step(self, actions: Mapping[str, Any]) -> tuple:
            if not self.agents:
                return {}, {}, {}, {}, {}
            act = np.array([[int(actions[a]) for a in self.possible_agents]], dtype=np.int64)
            _, rew, done, info = self.vec.step(act)
            ended = bool(done[0])
            terminal = bool(info["success"][0] or info["trapped"][0])
            obs = self._obs()
            infos = self._infos()
            rewards = {a: float(rew[0, i]) for i, a in enumerate(self.possible_agents)}
            terms = {a: ended and terminal for a in self.agents}
            truncs = {a: ended and not terminal for a in self.agents}
            if ended:
                self.agents = []
            return obs, rewards, terms, truncs, infos

        def state(self) -> np.ndarray:
            fin = self.vec.finished[0].astype(np.int64)
            return np.concatenate([self.vec.pos[0], fin, [self.vec.q[0]]]).astype(np.int64)

        def render(self) -> str | None:
            if self.render_mode != "ansi":
                return None
            names = [world.graph.labels[v] for v in self.vec.pos[0]]
            return f"t={int(self.vec.t[0])} q={int(self.vec.q[0])} at={names}"

        def close(self) -> None:
            pass

    return FspaParallelEnv()


def parallel_env_from_files(spec_path: str, world_path: str, reward: str = DEFAULT_REWARD, *,
                            weights_path: str | None = None, render_mode: str | None = None,
                            **kwargs: Any) -> Any:
    """:func:`parallel_env` of a spec file and a world file, through the one task loader
    (:func:`tltlc.task.load_task`: the same checks and errors as ``tltlc train``)."""
    task = load_task(spec_path, world_path, weights_path)
    return parallel_env(task.need_world(), task.fspa, reward, energy_table=task.energy,
                        render_mode=render_mode, predicates=task.predicates, **kwargs)
