"""A run's greedy deployment trajectory of one seed, replayed (``tltlc render world
--run``): positions, services, outcome, and the optimal makespan to compare with."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..automata.fspa import Fspa
from ..errors import ArtifactError, PlanError
from ..game.env import VecEnv
from ..game.rewards import Observation, Rewards
from ..product.plan import plan, step_servers
from .config import run_config
from .evaluate import controllers_of, rollout
from .records import RunMeta
from .reports import read_report
from .runs import POLICY_FORMAT, load_npz, load_run_game, read_run


@dataclass(frozen=True)
class Trajectory:
    """A greedy deployment rollout of one seed of a run.

    ``positions [T+1, n]``: vertex indices of ``x_0 .. x_T``; ``services``: ``(t, agent,
    request)`` for every service performed in step ``t -> t+1`` (the agent stands on
    ``positions[t]``, which is also ``positions[t+1]``)."""

    run: str
    seed: int
    algo: str
    reward: str
    positions: np.ndarray
    services: tuple[tuple[int, int, int], ...]
    steps: int
    success: bool
    trapped: bool
    optimal_makespan: int | None


def _load_policy(path: Path) -> dict[str, np.ndarray]:

    return load_npz(path, POLICY_FORMAT)


def default_seed(run_dir: Path, seeds: list[int], meta: RunMeta | None = None) -> int:
    """The first seed whose greedy rollout is optimal in ``report.json``, else the first
    (also where the report is damaged, or another run's: its run id is not that of the
    run's ``config.json``, ``meta``)."""
    p = run_dir / "report.json"
    if p.exists():
        try:
            report = read_report(p, meta)
            for row in report.get("per_seed", []):
                if row.get("optimal") and row.get("seed") in seeds:
                    return int(row["seed"])
        except ArtifactError:
            pass
    return seeds[0]


def greedy_trajectory(run_dir: str | Path, seed: int | None = None, *,
                      spec: str | Path | None = None,
                      world: str | Path | None = None) -> Trajectory:
    """Replay the run's policy of ``seed`` (default: :func:`default_seed`) greedily;
    ``spec`` and ``world``, where given, replace the files the run records (checked by
    hash, :func:`~tltlc.learn.config.run_config`)."""

    run = Path(run_dir)
    meta = read_run(run)
    cfg = run_config(run, meta, spec=spec, world=world)
    policy = _load_policy(run / "policy.npz")
    seeds = [int(s) for s in policy["seeds"]]
    if seed is None:
        seed = default_seed(run, seeds, meta)
    if seed not in seeds:
        raise ArtifactError(f"{run}: no seed {seed} in this run",
                            hint="its seeds are " + _ranges(seeds))
    game = load_run_game(run, meta, cfg)
    ctrl = controllers_of(policy)
    env = VecEnv(game.world, game.fspa, game.energy, Rewards.parse("original"),
                 Observation.parse(cfg.observation.terms), predicates=game.predicates)
    j = seeds.index(seed)
    q, steps, (pos, fin) = rollout(ctrl, env, np.array([j]), record=True)
    T = int(steps[0])
    assert pos is not None and fin is not None
    services = []
    index = {r.name: s for s, r in enumerate(game.world.requests)}
    for t in range(T):
        done = [int(r) for r in np.flatnonzero(fin[0, t + 1])]
        who = step_servers(game.world, done, [int(v) for v in pos[0, t]],
                           [int(v) for v in pos[0, t + 1]])
        services.extend(sorted(((t, i, index[name]) for i, name in who.items()),
                               key=lambda e: (e[2], e[1])))
    best = None
    if isinstance(game.fspa, Fspa):   # (a decomposed automaton: no planner, no optimum)
        try:
            got = plan(game.world, game.fspa, predicates=game.predicates)
            best = got.makespan if got.realizable else None
        except PlanError:   # a world too large to search: the trajectory without it
            best = None
    return Trajectory(str(run), seed, cfg.algo, cfg.reward.terms, pos[0, :T + 1].copy(),
                      tuple(services), T, bool(game.final[q[0]]), bool(game.trap[q[0]]),
                      best)


def _ranges(values: list[int]) -> str:
    """``0-3, 7, 9-10``."""
    out: list[str] = []
    for v in values:
        if out and out[-1].split("-")[-1] == str(v - 1):
            out[-1] = out[-1].split("-")[0] + f"-{v}"
        else:
            out.append(str(v))
    return ", ".join(out)
