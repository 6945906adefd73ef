"""``tltlc plan ... --out RUN``: the minimum-makespan plan written as a run folder whose
policy replays it by the clock (:mod:`tltlc.learn.algos.replay`; docs/learning.md, "The
plan as a policy")."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import PlanError
from ..game.env import num_observations
from ..product.dynamics import action_base
from ..product.plan import Plan
from ..world.model import World
from .algos.replay import ReplayAlgorithm
from .config import load_config, portable_config_json
from .runs import load_game, run_metadata, write_run_files

OBSERVATION = "vertex"   # the replay reads none of it


def plan_actions(world: World, result: Plan) -> np.ndarray:
    """``int64 [n, H]``: each agent's action at every step of the plan (ε after it)."""
    if not result.realizable or result.makespan is None:
        raise PlanError("no plan to replay: " + (result.reason or "the task is unrealizable"),
                        hint="a run folder of the plan needs a realizable task")
    n, H = len(world.agents), world.horizon
    base = action_base(world)
    out = np.full((n, H), base, dtype=np.int64)
    names = {r.name: k for k, r in enumerate(world.requests)}
    for i, ap in enumerate(result.agents):
        ag = world.agents[i]
        for t in range(result.makespan):
            v, nxt = ap.steps[t].vertex, ap.steps[t + 1]
            if nxt.service is not None:
                out[i, t] = base + 1 + ag.services.index(names[nxt.service])
            elif nxt.vertex != v:
                if world.actions == "vertices":
                    out[i, t] = nxt.vertex
                else:
                    out[i, t] = list(world.graph.neighbors[v]).index(nxt.vertex)
    return out


def write_plan_run(spec: str | Path, world: str | Path, out: str | Path, result: Plan,
                   weights: str | Path | None = None) -> Path:
    """Write the run folder ``out`` (config.json, policy.npz) of the plan ``result`` of the
    task ``spec`` in ``world``; refuses a folder that holds a run."""
    out = Path(out)
    if (out / "config.json").exists():
        raise PlanError(f"{out} already holds a run (config.json)",
                        hint="choose a new folder for the plan's run")
    cfg = load_config(None, {"algo": ReplayAlgorithm.name, "spec": str(spec),
                             "world": str(world), "weights": None if weights is None
                             else str(weights), "seeds": 1, "episodes": 1,
                             "observation": OBSERVATION, "reward": "original"})
    game = load_game(cfg)
    acts = plan_actions(game.world, result)
    V = num_observations(game.world, OBSERVATION)
    table = np.broadcast_to(acts[None, :, :, None], (1, *acts.shape, V)).copy()
    meta = run_metadata(cfg, game)
    meta["config"] = portable_config_json(cfg, out)
    out.mkdir(parents=True, exist_ok=True)
    write_run_files(out, meta, {"replay_action": table})
    return out
