"""The FSPA-augmented game behind PettingZoo's standard ``ParallelEnv`` API (docs/pettingzoo.md).

An optional extra (``pip install tltlc[pettingzoo]``): PettingZoo and Gymnasium are imported
with this module (not with ``import tltlc``); without them :class:`FspaParallelEnv` still
exists, and building one raises a :class:`~tltlc.errors.TltlcError` naming the extra.

Each agent observes the observation code of ``tltlc train``'s default observation
(``vertex+services+clock``: its vertex, its own finished services and the step, see
docs/learning.md, "Observations"; ``observation="vertex"`` gives the paper's ``O_i = V_i``)
and acts in ``Discrete(num_actions(i))`` (moves, ε, then its services, see docs/rewards.md);
``state()`` is the global state ``[v_1 .. v_n, finished bits.., q]`` and every agent's
``infos`` entry carries the FSPA state ``q`` and the step ``t``. An episode *terminates* when
q enters a final state or the trap, and is *truncated* at the world's horizon otherwise.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ..automata.decomposed import refuse_product
from ..automata.energy import Energy, energy
from ..automata.fspa import Fspa
from ..errors import TltlcError
from ..product.dynamics import GameError
from ..task import load_task
from ..world.model import World
from .env import VecEnv
from .rewards import DEFAULT_OBSERVATION, DEFAULT_REWARD

if TYPE_CHECKING:
    from pettingzoo import ParallelEnv
else:
    try:
        from pettingzoo import ParallelEnv
    except ImportError:  # pragma: no cover - depends on the install
        ParallelEnv = object

RENDER_MODES = ("ansi",)
"""The render modes the adapter supports (and ``None``: no rendering)."""


class FspaParallelEnv(ParallelEnv):
    """A PettingZoo ``ParallelEnv`` of the FSPA-POSG of ``world`` and ``fspa``.

    ``reward`` and the keyword arguments are :meth:`~tltlc.game.env.VecEnv.of`'s (one default
    per knob, those of ``tltlc train``); ``observation`` defaults to ``tltlc train``'s
    (``vertex+services+clock``). ``render_mode`` is ``None`` or ``"ansi"`` (``render()``
    returns one line of text); any other mode is a :class:`~tltlc.product.dynamics.GameError`.
    """

    metadata = {"name": "tltlc_fspa_posg_v0", "render_modes": list(RENDER_MODES),
                "is_parallelizable": True}

    def __init__(self, world: World, fspa: Fspa, reward: str = DEFAULT_REWARD, *,
                 energy_table: Energy | None = None,
                 energy_world: Mapping[int, float | None] | None = None,
                 render_mode: str | None = None, observation: str = DEFAULT_OBSERVATION,
                 **kwargs: Any) -> None:
        try:
            from gymnasium import spaces
        except ImportError as exc:  # pragma: no cover - depends on the install
            raise TltlcError("the PettingZoo adapter needs the optional extra",
                             hint="pip install 'tltlc[pettingzoo]'") from exc
        if ParallelEnv is object:  # pragma: no cover - gymnasium without pettingzoo
            raise TltlcError("the PettingZoo adapter needs the optional extra",
                             hint="pip install 'tltlc[pettingzoo]'")
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise GameError(f"unsupported render_mode {render_mode!r}",
                            hint="use render_mode='ansi' (text) or None")
        self.world, self.fspa = world, fspa
        self.vec = VecEnv.of(world, fspa, energy_table or energy(fspa), reward, energy_world,
                             observation=observation, **kwargs)
        self.render_mode = render_mode
        self.possible_agents = [a.name for a in world.agents]
        self.agents: list[str] = []
        no = self.vec.num_observations   # the observation codes (VecEnv's observation)
        self._obs_spaces = {a: spaces.Discrete(no) for a in self.possible_agents}
        self._act_spaces = {a: spaces.Discrete(self.vec.num_actions(i))
                            for i, a in enumerate(self.possible_agents)}
        n, r = len(world.agents), len(world.requests)
        nv = world.graph.num_vertices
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
        """With ``render_mode="ansi"``, one line: the step, the FSPA state, where each agent
        is; else None."""
        if self.render_mode != "ansi":
            return None
        names = [self.world.graph.labels[v] for v in self.vec.pos[0]]
        return f"t={int(self.vec.t[0])} q={int(self.vec.q[0])} at={names}"

    def close(self) -> None:
        pass


def parallel_env(world: World, fspa: Fspa, reward: str = DEFAULT_REWARD, *,
                 energy_table: Energy | None = None,
                 energy_world: Mapping[int, float | None] | None = None,
                 render_mode: str | None = None, **kwargs: Any) -> FspaParallelEnv:
    """A PettingZoo ``ParallelEnv`` for ``world`` and ``fspa``: :class:`FspaParallelEnv`."""
    return FspaParallelEnv(world, fspa, reward, energy_table=energy_table,
                           energy_world=energy_world, render_mode=render_mode, **kwargs)


def parallel_env_from_files(spec_path: str, world_path: str, reward: str = DEFAULT_REWARD, *,
                            weights_path: str | None = None, render_mode: str | None = None,
                            **kwargs: Any) -> FspaParallelEnv:
    """:func:`parallel_env` of a spec file and a world file, through the one task loader
    (:func:`tltlc.task.load_task`: the same checks and errors as ``tltlc train``)."""
    task = load_task(spec_path, world_path, weights_path)
    fspa = refuse_product(task.fspa, "the PettingZoo adapter steps one automaton",
                          task.spec_path)
    return parallel_env(task.need_world(), fspa, reward, energy_table=task.energy,
                        render_mode=render_mode, predicates=task.predicates, **kwargs)
