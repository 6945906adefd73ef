"""Resource preflight: the memory a training or an evaluation needs, estimated from its
settings before anything is allocated (docs/learning.md, "Resource preflight").

The big arrays are known from the settings: the policy tables, the learner's traces of a
batch of episodes, the curves, the environment's joint tables and evaluate's rollouts. The
estimate is an upper bound within about 2x; when it exceeds the memory available (Linux:
``MemAvailable`` of ``/proc/meminfo``, the cgroup's ``memory.max`` and ``RLIMIT_AS``, where
set) or ``--max-memory``, the run is refused with a :class:`ResourceError` that names the
estimate, its largest part and the settings to change. The limit, the message and the checks
of ``plan``, ``check`` and ``compile`` are in :mod:`tltlc.resources`.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..game.env import MAX_JOINT_ENTRIES, num_observations
from ..game.rewards import NEEDS_ENERGY_WORLD
from ..limits import count_text
from ..product.dynamics import num_actions
from ..product.reach import (
    WORLD_CHANGE,
    WORLD_ENERGY,
    joint_counts,
    world_graph_part,
    world_search_parts,
)
from ..product.togo import exact_table_fits
from ..resources import (
    BASE_BYTES,
    MemoryWarning,
    Part,
    ResourceError,
    memory_limits,
    parse_size,
    refuse,
)
from ..world.model import World
from .config import TrainConfig
from .groups import resolve_observation

__all__ = ["BASE_BYTES", "FLOAT", "MemoryWarning", "Part", "ResourceError", "Sizes",
           "check_evaluate", "check_train", "memory_limits", "parse_size", "policy_tables_part",
           "train_parts", "traces_part"]

FLOAT = 8


def _sizes(world: World) -> tuple[int, int, int, int]:
    n = len(world.agents)
    V = world.graph.num_vertices
    A = max(num_actions(world, i) for i in range(n))
    return n, V, A, world.horizon


def _joint_bytes(world: World, Q: int, k: int) -> int:
    n_pos = 1
    for a in world.agents:
        n_pos *= len(a.reach)
    entries = (n_pos << len(world.requests)) * (3 * Q + k)
    return 2 * FLOAT * entries if entries <= MAX_JOINT_ENTRIES else 0


def _togo_parts(cfg: TrainConfig, world: World, Q: int, bound_states: int | None = None
                ) -> list[Part]:
    """The time-to-go table of the ``togo`` reward and the world graph it is computed on:
    position tuples x FSPA states, and every tuple's joint outcomes (at most the product of
    the agents' action counts): :func:`~tltlc.product.reach.world_graph_part`, the one
    estimate of a joint world graph. Products over the agents are exact integers, shown by
    :func:`~tltlc.limits.count_text` and sized by ``size_text`` without a float: 3000
    agents make numbers of thousands of digits, which crashed the message (issue 27)."""
    if "togo" not in cfg.reward.terms.split("+"):
        return []
    if cfg.reward.togo == "bound" or (cfg.reward.togo == "auto"
                                      and not exact_table_fits(world, Q)):
        n, V = len(world.agents), world.graph.num_vertices   # the bound's H tables
        states = Q if bound_states is None else bound_states   # (a product: sum_c Q_c)
        return [Part("the time-to-go bound", 3 * FLOAT * n * V * states,
                     f"24 bytes x {n} agents x {V} vertices x the components' states",
                     "the world's agents or vertices", "world")]
    tuples, _ = joint_counts(world)
    change = f"{WORLD_CHANGE}, or a reward without togo"
    return [Part("the time-to-go table", 2 * FLOAT * tuples * Q + (32 << 20),
                 f"16 bytes x {count_text(tuples)} position tuples x {Q} FSPA states + "
                 "32 MiB", change, "world"),
            world_graph_part(world, "the time-to-go table", change)]


def _world_energy_parts(cfg: TrainConfig, world: World, Q: int) -> list[Part]:
    """The world energy's search (Jw over the edges the world can take within the horizon:
    :func:`~tltlc.product.reach.world_reach`) for a reward that reads it (``phi``, ``Jw``):
    its world graph and product states (:func:`~tltlc.product.reach.world_search_parts`,
    the estimate the search itself decides up front). Another reward goes on without Jw
    where that search does not fit (its end energy is then J), so only these count it."""
    if not any(t in NEEDS_ENERGY_WORLD for t in cfg.reward.terms.split("+")):
        return []
    return world_search_parts(world, Q, WORLD_ENERGY,
                              change=f"{WORLD_CHANGE}, or a reward without "
                                     f"{' or '.join(NEEDS_ENERGY_WORLD)}")


@dataclass(frozen=True)
class Sizes:
    """The sizes a training's arrays are made of: ``n`` agents, ``V`` observations, ``A``
    actions (the most of any agent), horizon ``H``, ``S`` seeds, memory ``M``, ``E``
    episodes."""

    n: int
    V: int
    A: int
    H: int
    S: int
    M: int
    E: int


def policy_tables_part(z: Sizes) -> Part:
    """The policy graphs' tables (parameters, Adam's moments, the best seen)."""
    return Part("the policy tables", 5 * FLOAT * z.S * z.n * z.M * z.V * (z.A + z.M),
                f"40 bytes x seeds {z.S} x {z.n} agents x memory {z.M} x {z.V} observations "
                f"x ({z.A} actions + memory {z.M})", "--memory, --seeds or the "
                "observation", "memory" if z.M >= 10 else "seeds")


def traces_part(z: Sizes, name: str, batch: int, batch_field: str | None, change: str,
                batch_default: int = 1) -> Part:
    """The traces of one batch of ``batch`` episodes per seed (``batch_field``: the setting
    that sets it, if any, with its ordinary size ``batch_default``), named ``name``."""
    rows = z.S * batch
    shown = f"{batch_field} {batch} x " if batch_field else ""
    # the field named first: the largest factor against its ordinary size
    ratios = {"seeds": z.S / 100, "horizon": z.H / 100, "memory": z.M / 10}
    if batch_field:
        ratios[batch_field] = batch / batch_default
    return Part(f"{name} traces of a batch of episodes",
                2 * FLOAT * z.H * rows * z.n * (z.A + z.M + 32),
                f"16 bytes x horizon {z.H} x seeds {z.S} x {shown}{z.n} agents x "
                f"({z.A} actions + memory {z.M} + 32)", change,
                max(ratios, key=lambda key: ratios[key]))


def train_parts(cfg: TrainConfig, world: World, Q: int, k: int,
                bound_states: int | None = None) -> list[Part]:
    """The big arrays of a training of ``cfg`` in ``world`` with an FSPA of ``Q`` states
    over ``k`` predicates, each with the formula of its size (the learner's own:
    :meth:`~tltlc.learn.algos.base.Algorithm.memory_parts`)."""
    n, V, A, H = _sizes(world)
    V = num_observations(world, resolve_observation(cfg, world).observation.terms)
    S, M, E = cfg.run.seeds, cfg.graph.memory, cfg.run.episodes
    parts = [Part("the curves", 17 * E * S, f"17 bytes x episodes {E} x seeds {S}",
                  "--episodes or --seeds", "episodes" if E >= S else "seeds")]
    parts += cfg.algorithm.memory_parts(cfg, Sizes(n, V, A, H, S, M, E))
    parts.append(Part("the joint tables", _joint_bytes(world, Q, k), "the world's size",
                      "the world's agents or requests", "world"))
    return (parts + _togo_parts(cfg, world, Q, bound_states)
            + _world_energy_parts(cfg, world, Q))


def check_train(cfg: TrainConfig, world: World, Q: int, k: int,
                max_memory: str | int | None = None, *, bound_states: int | None = None
                ) -> None:
    """Refuse a training whose estimated memory exceeds the limit (:class:`ResourceError`).
    ``bound_states``: the states the time-to-go bound's tables have (a decomposed
    automaton's components' sum; default ``Q``)."""
    refuse("the training", train_parts(cfg, world, Q, k, bound_states), max_memory)


def check_evaluate(cfg: TrainConfig, world: World, episodes: int, batch_rows: int,
                   max_memory: str | int | None = None) -> None:
    """Refuse an evaluation of ``episodes`` rollouts per seed whose estimated memory
    exceeds the limit; ``batch_rows`` is how many rollouts evaluate steps together."""
    n, V, A, H = _sizes(world)
    V = num_observations(world, resolve_observation(cfg, world).observation.terms)
    S, M, K = cfg.run.seeds, cfg.graph.memory, episodes
    rows = min(S, max(1, batch_rows // K)) * K if K else 0
    parts = [
        Part("the stochastic rollouts", rows * (4 * FLOAT * H * n + 40 * FLOAT),
             f"rollouts stepped together {rows} (max(1, {batch_rows} // episodes {K}) "
             f"seeds x episodes {K}) x (32 bytes x horizon {H} x {n} agents + 320)",
             "--episodes", "--episodes"),
        Part("the greedy rollouts", S * H * n * 2 * FLOAT,
             f"16 bytes x seeds {S} x horizon {H} x {n} agents", "the run's seeds", "seeds"),
        Part("the policy tables", 2 * FLOAT * S * n * M * V * (A + M),
             f"16 bytes x seeds {S} x {n} agents x memory {M} x {V} observations x "
             f"({A} actions + memory {M})", "the run's memory", "memory"),
    ]
    refuse("the evaluation", parts, max_memory)
