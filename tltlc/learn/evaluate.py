"""Deployment-mode evaluation of a training run, and reports side by side.

In deployment every agent acts from its own vertex and its own memory node only
(docs/learning.md, "Evaluation"). Per seed:

- the **greedy** rollout: argmax node, argmax action. Success (the FSPA reaches a final
  state), steps, and **optimal**: success within the planner's optimal makespan
  (:func:`tltlc.product.plan.plan`; null where the planner's search does not fit its
  memory or ``max_states``: :func:`optimum`), and the robustness of its trajectory (the
  spec's formula on the predicate values of ``x_0 .. x_T``, :func:`tltlc.robustness_batch`);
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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..allocator import keep_freed_memory
from ..artifacts import json_bytes, write_atomic
from ..automata.product import ProductFspa
from ..errors import ArtifactError, PlanError
from ..game.env import VecEnv
from ..game.rewards import Observation, Rewards
from ..logic.robustness import DEFAULT_RHO_MAX, robustness_of_prefixes
from ..product.bound import time_to_go_bound
from ..product.plan import plan
from ..product.search import DEFAULT_MAX_STATES
from ..product.stochastic import optimum as stochastic_optimum
from ..resources import ResourceError, memory_budget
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
from .records import Rate, Report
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


@dataclass(frozen=True)
class Optimum:
    """What the planner says of a run's task (:func:`optimum`): the optimal ``makespan``,
    or None with the ``reason`` (one sentence); ``known`` whether a greedy rollout can be
    judged optimal: True where the planner decided (a plan, or none within the horizon:
    then no rollout is optimal), False where its search did not fit (``optimal_rate`` and
    each seed's ``optimal`` are then null). (A makespan lower bound, for tasks whose optimum
    is not known, belongs here beside ``reason``: not computed yet.)"""

    makespan: int | None
    reason: str | None
    known: bool


def optimum(game, max_states: int = DEFAULT_MAX_STATES) -> Optimum:
    """The optimal makespan of ``game``'s task (:func:`tltlc.product.plan.plan`, within
    ``max_states`` and the memory budget open around it), or why there is none: the
    planner's reason where no plan reaches a final state within the horizon, or the refusal
    of its search (its memory, ``max_states``), after which the evaluation goes on without
    an optimum."""
    if isinstance(game.fspa, ProductFspa):
        return Optimum(None, "the planner searches one automaton; this spec's automaton is "
                       f"decomposed into {len(game.fspa.components)} components", False)
    try:
        best = plan(game.world, game.fspa, predicates=game.predicates, max_states=max_states)
    except (PlanError, ResourceError) as err:   # ResourceError: a --max-memory limit
        return Optimum(None, f"the planner's search for the optimal makespan did not fit: "
                       f"{err.message}", False)
    if best.realizable:
        return Optimum(best.makespan, None, True)
    return Optimum(None, best.reason, True)


def start_lower_bound(game, env) -> int | None:
    """A lower bound of the optimal makespan where the planner gives none: the time-to-go
    bound (:mod:`tltlc.product.bound`) at the first state; None where it says success
    cannot be reached."""
    env.reset(1)
    bound = time_to_go_bound(game.world, game.fspa)
    q = env.q
    if bound.tracked:   # over the formula's components: their codes at x_0
        assert bound.product is not None
        q = np.array([bound.product.start_code(game.predicates, env.pos[0],
                                               len(game.world.requests))])
    lb = bound(env.pos, q)[0]
    return int(lb) if np.isfinite(lb) else None


def evaluate(run_dir: str | Path, episodes: int = 100, *, write: bool = True,
             spec: str | Path | None = None, world: str | Path | None = None,
             max_memory: str | int | None = None,
             max_states: int = DEFAULT_MAX_STATES) -> Report:
    """Evaluate the run in ``run_dir`` in deployment mode; writes ``report.json``.

    The report records what it was computed from (:mod:`tltlc.learn.reports`): the run's
    id, the fingerprints of its policy.npz and curves.npz, and its own digest.
    ``episodes`` is the number ``K`` of stochastic rollouts per seed (0: greedy only);
    ``spec`` and ``world``, where given, replace the files the run records (moved
    elsewhere: checked by hash, :func:`~tltlc.learn.config.run_config`). The world searches
    (the planner's optimum, ``max_states`` at most, and the world energy Jw of the
    diagnostics) run within ``max_memory`` (else the process's limits); where one does not
    fit, the report goes without it (:func:`optimum`; ``best_Jw`` null)."""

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
    with memory_budget(max_memory):   # the searches below check their memory against it
        best = optimum(game, max_states)
        info = state_info(game)       # (Jw: None where its world search does not fit)
    makespan = best.makespan

    env = VecEnv(game.world, game.fspa, game.energy, Rewards.parse("original"),
                 Observation.parse(cfg.observation.terms), predicates=game.predicates)
    tables = {k: v for k, v in (("J", info.J_array()), ("Jw", info.Jw_array()))
              if v is not None}
    lowest = {k: np.full(S, np.inf) for k in tables}

    def reached(env) -> None:   # the lowest energy of the states each rollout went through
        for k, low in lowest.items():
            np.minimum(low, tables[k][env.q], out=low)

    lower = makespan if makespan is not None else start_lower_bound(game, env)
    q, steps, (pos, fin) = rollout(ctrl, env, np.arange(S), record=True, on_step=reached)
    success = game.final[q]
    trapped = game.trap[q]
    optimal = success & (steps <= makespan) if makespan is not None else np.zeros(S, bool)
    judged = best.known   # False: the optimum is not known, so neither is "optimal"
    rob = trajectory_robustness(game, pos, fin, steps)

    K = int(episodes)
    stoch = np.zeros(S)
    noisy = game.world.stochastic   # a third channel: the slips and failures of each step
    noisy_success = np.zeros((S, K), dtype=bool)
    noisy_steps = np.zeros((S, K), dtype=np.int64)
    if K:
        n, H = env.n, env.horizon
        C = 3 if noisy else 2
        gens = [generator(seed_sequences(s)[1]) for s in seeds]
        per = max(1, MAX_BATCH_ROWS // K)
        for lo in range(0, S, per):
            idx = np.arange(lo, min(S, lo + per))
            u = np.stack([gens[j].random((K, H, C, n)) for j in idx])    # [s, K, H, C, n]
            u = np.ascontiguousarray(u.transpose(2, 3, 0, 1, 4)).reshape(H, C, -1)
            if noisy:
                env.noise = u[:, 2]
            qs, _, _ = rollout(ctrl, env, np.repeat(idx, K), u)
            stoch[idx] = game.final[qs].reshape(len(idx), K).mean(axis=1)
            if noisy:   # the deployed (greedy) policy under the same slips and failures
                env.noise = u[:, 2]
                qg, tg, _ = rollout(ctrl, env, np.repeat(idx, K))
                noisy_success[idx] = game.final[qg].reshape(len(idx), K)
                noisy_steps[idx] = tg.reshape(len(idx), K)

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
        "optimal_reason": best.reason,
        "makespan_lower_bound": lower,
        "time_to_go": (cfg.reward.togo if "togo" in cfg.reward.terms.split("+") else None),
        "horizon": game.world.horizon,
        "optimal_rate": _rate(k_opt, S) if judged else None,
        "greedy_success_rate": _rate(k_succ, S),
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
             "optimal": bool(optimal[j]) if judged else None,
             "greedy_robustness": float(rob[j]),
             "stochastic_success": float(stoch[j]) if K else None,
             "greedy_end_state": int(q[j]), "greedy_best_J": as_number(lowest["J"][j])}
            for j in range(S)],
        "content_sha256": "",   # (not in its own digest)
    }
    if noisy:
        with memory_budget(max_memory):
            report["stochastic_world"] = stochastic_summary(game, noisy_success, noisy_steps,
                                                            K, max_states)
    report["content_sha256"] = report_digest(report)
    if write:
        write_atomic(run / "report.json", json_bytes(report))
    return report


def stochastic_summary(game, success: np.ndarray, steps: np.ndarray, K: int,
                       max_states: int = DEFAULT_MAX_STATES) -> dict[str, Any]:
    """The report's ``stochastic_world`` (docs/learning.md, "Evaluation in a stochastic
    world"): the deployed policy's success probability over ``K`` rollouts per seed under
    slips and failures (``success``/``steps`` ``[S, K]``), with its Wilson interval, beside
    the centralized optimum (:func:`tltlc.product.stochastic.optimum`) and their ratio, and
    the makespan distribution of the successes."""
    best_p: float | None = None
    best_t: float | None = None
    reason: str | None = None
    if isinstance(game.fspa, ProductFspa):
        reason = "the stochastic planner searches one automaton; this spec's is decomposed"
    else:
        try:
            o = stochastic_optimum(game.world, game.fspa, predicates=game.predicates,
                                   max_states=max_states)
            best_p, best_t = o.probability, o.makespan
        except (PlanError, ResourceError) as err:
            reason = f"the stochastic planner did not fit: {err.message}"
    S = success.shape[0]
    k, total = int(success.sum()), S * K
    rate = _rate(k, total) if total else None
    done = steps[success]
    makespan = None
    if len(done):
        values, counts = np.unique(done, return_counts=True)
        makespan = {"mean": float(done.mean()),
                    "quantiles": {str(q): float(np.quantile(done, q / 100, method="lower"))
                                  for q in (10, 50, 90)},
                    "histogram": [[int(t), int(c)] for t, c in zip(values, counts,
                                                                   strict=True)]}
    return {
        "slip": [a.slip for a in game.world.agents],
        "fail": [a.fail for a in game.world.agents],
        "rollouts_per_seed": K,
        "optimal_probability": best_p,
        "optimal_expected_makespan": best_t,
        "optimal_reason": reason,
        "greedy_success": rate,
        "ratio": (rate["value"] / best_p if rate is not None and best_p else None),
        "per_seed": [float(x) for x in success.mean(axis=1)] if K else None,
        "makespan": makespan,
    }


def _rate(k: int, n: int) -> Rate:
    return {"value": k / n, "count": k, "wilson95": list(wilson(k, n))}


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
            tail_trap = float(info.trap_at(rows).mean())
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
