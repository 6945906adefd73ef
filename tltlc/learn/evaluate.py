"""Deployment-mode evaluation of a training run, and reports side by side.

In deployment every agent acts from its own vertex and its own memory node only
(docs/learning.md, "Evaluation"). Per seed:

- the **greedy** rollout: argmax node, argmax action. Success (the FSPA reaches a final
  state), steps, and **optimal**: success within the planner's optimal makespan
  (:func:`tltlc.product.plan.plan`), and the robustness of its trajectory (the spec's
  formula on the predicate values of ``x_0 .. x_T``, :func:`tltlc.robustness_batch`);
- ``K`` **stochastic** rollouts (the trained distributions: Boltzmann at ``tau`` for policy
  graphs, epsilon-greedy for Q-learning), from the seed's evaluation stream: the success
  probability.

Aggregates: the rate of convergence to the optimal policy (the paper's Table 1: the share
of seeds whose greedy rollout is optimal) with a Wilson 95 % interval, the greedy and
stochastic success rates, mean steps, robustness; and where the episodes end
(:mod:`tltlc.learn.diagnostics`): the FSPA states of the greedy rollouts' ends and of the
last tenth of the training episodes (curves.npz) with each state's J and Jw, the trap
shares, and the lowest J (and Jw) the greedy rollouts reached.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..allocator import keep_freed_memory
from ..artifacts import json_bytes, write_atomic
from ..errors import ArtifactError
from ..game.env import VecEnv
from ..game.rewards import Observation, Rewards
from ..logic.robustness import DEFAULT_RHO_MAX, robustness_of_prefixes
from ..product.plan import plan
from .config import run_config
from .diagnostics import (
    TRAINING_TAIL,
    StateInfo,
    as_number,
    best_energy,
    end_states,
    state_info,
)
from .policy_graph import Controllers, greedy, run_policy_graphs
from .preflight import check_evaluate
from .records import Report
from .reports import (
    REPORT_FORMAT,
    REPORT_VERSION,
    format_reports,
    report_digest,
    report_files,
    run_settings,
    wilson,
)
from .rng import generator, seed_sequences
from .runs import CURVES_FORMAT, POLICY_FORMAT, load_npz, load_run_game, read_run

MAX_BATCH_ROWS = 20_000   # episodes stepped together in the stochastic rollouts


def controllers_of(policy: dict[str, np.ndarray]) -> Controllers:
    """The deployed controllers of a policy.npz (its learner's algorithm reads it)."""
    from .algos import algorithm

    name = str(policy["algo"])
    alg = algorithm(name)
    if alg is None:
        raise ArtifactError(f"unknown learner {name!r} in a policy file")
    return alg.controllers(policy)


def rollout(ctrl: Controllers, env, seed_index: np.ndarray, u: np.ndarray | None = None,
            record: bool = False, on_step=None):
    """Run one episode per entry of ``seed_index`` (indices into the controllers' seeds):
    :func:`~tltlc.learn.policy_graph.run_policy_graphs` with ``ctrl``'s tables.

    ``u`` is ``None`` for the greedy rollout, else the uniforms ``[H, 2, B * n]`` (node,
    action). Returns ``(q_end [B], steps [B], trajectory)``; with ``record`` the trajectory
    is ``(positions [B, H+1, n], finished [B, H+1, R])`` (rows frozen after their end).
    ``on_step(env)`` is called after the reset and after every step."""
    n, V = env.n, ctrl.V
    base = (np.asarray(seed_index)[:, None] * n + np.arange(n)) * (ctrl.M * V)
    if u is None:
        return run_policy_graphs(env, base, V, greedy(ctrl.greedy_node),
                                 greedy(ctrl.greedy_action), record=record, on_step=on_step)
    return run_policy_graphs(env, base, V, lambda t, r: ctrl.node_cdf.sample(r, u[t, 0]),
                             lambda t, r: ctrl.action_cdf.sample(r, u[t, 1]), record=record,
                             on_step=on_step)


def trajectory_robustness(game, pos: np.ndarray, fin: np.ndarray, steps: np.ndarray
                          ) -> np.ndarray:
    """rho(x_{0:T}, phi) of each row's trajectory (its own length ``T = steps``)."""
    B, H1, n = pos.shape
    vals = game.predicates.values(pos.reshape(-1, n), fin.reshape(B * H1, -1))
    vals = np.clip(vals, -DEFAULT_RHO_MAX, DEFAULT_RHO_MAX).reshape(B, H1, -1)
    return robustness_of_prefixes(game.spec.formula, lambda r, T: vals[r, :T + 1], steps,
                                  list(game.fspa.predicates))


def evaluate(run_dir: str | Path, episodes: int = 100, *, write: bool = True,
             spec: str | Path | None = None, world: str | Path | None = None,
             max_memory: str | int | None = None) -> Report:
    """Evaluate the run in ``run_dir`` in deployment mode; writes ``report.json``.

    The report records what it was computed from (:mod:`tltlc.learn.reports`): the run's
    id, the fingerprints of its policy.npz and curves.npz, and its own digest.
    ``episodes`` is the number ``K`` of stochastic rollouts per seed (0: greedy only);
    ``spec`` and ``world``, where given, replace the files the run records (moved
    elsewhere: checked by hash, :func:`~tltlc.learn.config.run_config`)."""

    keep_freed_memory()   # the rollouts' temporaries stay in the heap (tltlc/allocator.py)
    run = Path(run_dir)
    if episodes < 0:
        raise ArtifactError(f"the number of evaluation episodes must be >= 0, got {episodes}")
    meta = read_run(run)
    cfg = run_config(run, meta, spec=spec, world=world)
    game = load_run_game(run, meta, cfg)
    check_evaluate(cfg, game.world, int(episodes), MAX_BATCH_ROWS, max_memory)
    policy = load_npz(run / "policy.npz", POLICY_FORMAT)
    files = report_files(run)   # (curves.npz is read and checked below)
    ctrl = controllers_of(policy)
    seeds = [int(s) for s in policy["seeds"]]
    S = len(seeds)
    best = plan(game.world, game.fspa, predicates=game.predicates)
    makespan = best.makespan if best.realizable else None

    env = VecEnv(game.world, game.fspa, game.energy, Rewards.parse("original"),
                 Observation.parse(cfg.observation.terms), predicates=game.predicates)
    info = state_info(game)
    tables = {k: v for k, v in (("J", info.J_array()), ("Jw", info.Jw_array()))
              if v is not None}
    lowest = {k: np.full(S, np.inf) for k in tables}

    def reached(env) -> None:   # the lowest energy of the states each rollout went through
        for k, low in lowest.items():
            np.minimum(low, tables[k][env.q], out=low)

    q, steps, (pos, fin) = rollout(ctrl, env, np.arange(S), record=True, on_step=reached)
    success = game.final[q]
    trapped = game.trap[q]
    optimal = success & (steps <= makespan) if makespan is not None else np.zeros(S, bool)
    rob = trajectory_robustness(game, pos, fin, steps)

    K = int(episodes)
    stoch = np.zeros(S)
    if K:
        n, H = env.n, env.horizon
        gens = [generator(seed_sequences(s)[1]) for s in seeds]
        per = max(1, MAX_BATCH_ROWS // K)
        for lo in range(0, S, per):
            idx = np.arange(lo, min(S, lo + per))
            u = np.stack([gens[j].random((K, H, 2, n)) for j in idx])    # [s, K, H, 2, n]
            u = np.ascontiguousarray(u.transpose(2, 3, 0, 1, 4)).reshape(H, 2, -1)
            qs, _, _ = rollout(ctrl, env, np.repeat(idx, K), u)
            stoch[idx] = game.final[qs].reshape(len(idx), K).mean(axis=1)

    k_opt, k_succ = int(optimal.sum()), int(success.sum())
    where = _where_episodes_end(run, seeds, q, trapped, lowest, tables, info, env)
    report: Report = {
        "format": REPORT_FORMAT,
        "version": REPORT_VERSION,
        "run": str(run),
        "run_id": meta.get("run_id"),     # None for a run of run format 1
        "tltlc_version": __version__,
        "files": files,
        "algo": cfg.algo,
        "reward": cfg.reward.terms,
        "seeds": S,
        "episodes_trained": cfg.run.episodes,
        "evaluation_episodes": K,
        "optimal_makespan": makespan,
        "horizon": game.world.horizon,
        "optimal_rate": {"value": k_opt / S, "count": k_opt, "wilson95": list(wilson(k_opt, S))},
        "greedy_success_rate": {"value": k_succ / S, "count": k_succ,
                                "wilson95": list(wilson(k_succ, S))},
        "greedy_trap_rate": float(trapped.mean()),
        "greedy_mean_steps": float(steps.mean()),
        "greedy_mean_steps_success": float(steps[success].mean()) if k_succ else None,
        "stochastic_success_rate": float(stoch.mean()) if K else None,
        "robustness": {"mean": float(rob.mean()), "min": float(rob.min()),
                       "max": float(rob.max()), "positive": float((rob > 0).mean())},
        "end_states": where["end_states"],
        "best_J": where["best_J"],
        "best_Jw": where["best_Jw"],
        "trap_share": where["trap_share"],
        "training_end_states": where["training_end_states"],
        "per_seed": [
            {"seed": seeds[j], "greedy_success": bool(success[j]), "greedy_steps": int(steps[j]),
             "optimal": bool(optimal[j]), "greedy_robustness": float(rob[j]),
             "stochastic_success": float(stoch[j]) if K else None,
             "greedy_end_state": int(q[j]), "greedy_best_J": as_number(lowest["J"][j])}
            for j in range(S)],
        "content_sha256": "",   # (not in its own digest)
    }
    report["content_sha256"] = report_digest(report)
    if write:
        write_atomic(run / "report.json", json_bytes(report))
    return report


def _where_episodes_end(run: Path, seeds: list[int], q: np.ndarray, trapped: np.ndarray,
                        lowest: dict[str, np.ndarray], tables: dict[str, np.ndarray],
                        info: StateInfo, env) -> dict[str, Any]:
    """The report's diagnostics (docs/learning.md, "Diagnostics"): the greedy rollouts'
    end states, the lowest J (and Jw) they reached, and the end states of the last tenth of
    the training episodes (None for a run without curves.npz)."""
    env.reset(1)
    q0 = int(env.q[0])                     # the state every episode starts in
    out: dict = {
        "end_states": end_states(q, info),
        "best_J": best_energy(lowest["J"], tables["J"][q0]),
        "best_Jw": best_energy(lowest["Jw"], tables["Jw"][q0]) if "Jw" in lowest else None,
    }
    tail, tail_trap = None, None
    path = run / "curves.npz"
    if path.exists():
        curves = load_npz(path, CURVES_FORMAT)
        last_q = curves.get("last_q")
        if last_q is not None and last_q.ndim == 2 and last_q.shape[0] > 0 and \
                [int(s) for s in curves.get("seeds", [])] == seeds:
            E = last_q.shape[0]
            k = max(1, math.ceil(TRAINING_TAIL * E))
            rows = last_q[E - k:]
            tail = {"episodes": [E - k + 1, E], "states": end_states(rows, info)}
            tail_trap = float(np.asarray(info.trap)[rows].mean())
    out["trap_share"] = {"greedy": float(trapped.mean()), "training": tail_trap}
    out["training_end_states"] = tail
    return out


def evaluate_main(runs: Sequence[str], episodes: int = 100, *, spec: str | None = None,
                  world: str | None = None, max_memory: str | None = None
                  ) -> tuple[list[Report], str]:
    """``tltlc evaluate RUN...``: evaluate each run (writing its report.json); returns the
    reports and the side-by-side table. ``spec`` and ``world``, where given, are the runs'
    inputs moved elsewhere (checked by hash against each run)."""
    reports = [evaluate(r, episodes, spec=spec, world=world, max_memory=max_memory)
               for r in runs]
    settings = [run_settings(read_run(Path(r))) for r in runs] if len(runs) > 1 else None
    return reports, format_reports(reports, settings=settings)
