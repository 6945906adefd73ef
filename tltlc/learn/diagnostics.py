"""Diagnostics a user can read: where episodes end, the metrics file, the stall warning.

docs/learning.md, "Diagnostics":

- :func:`state_info`: every FSPA state's J, Jw (the energy over the edges the world can
  take; None where it cannot be computed), final and trap flags;
- :func:`end_states`: a histogram of the FSPA states episodes ended in, with each state's
  J and Jw (``tltlc evaluate``'s ``end_states`` and ``training_end_states``), and
  :func:`format_end_state`, one entry as the printed table shows it;
- :func:`metrics_csv`: ``metrics.csv``, one row per :data:`METRICS_EVERY` episodes over
  all seeds, computed from curves.npz's arrays only (so its bytes are a function of the
  curves: the same for any number of workers and after a resume);
- :class:`StallWatch`: the one-line warning of ``tltlc train`` when, after a tenth of the
  budget, no episode has succeeded and the trap share is rising;
- :func:`success_tenths` and :func:`success_fall`: the training success of each tenth of
  the episodes, and the one-line warning of ``tltlc train`` at the end of a run whose last
  tenth succeeds markedly less often than its best one (docs/learning.md, "Sampling
  collapse").
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..automata.product import ProductFspa, StateVector
from ..errors import TltlcError
from ..game.rewards import DEFAULT_OBSERVATION, OURS, parse_reward

if TYPE_CHECKING:
    from .config import TrainConfig

METRICS_FILE = "metrics.csv"
METRICS_EVERY = 100           # episodes per row of metrics.csv (the last row may hold fewer)
TRAINING_TAIL = 0.1           # evaluate: the last tenth of the training episodes
TOP_STATES = 3                # end states shown per run in the printed table
STALL_AFTER = 0.1             # the stall check starts after this share of the budget
STALL_Z = 3.0                 # the trap share's rise must be this many standard errors
STALL_MIN_RISE = 0.05         # ... and at least this many points of share
FALL_TENTHS = 10              # success_fall: the episodes split into this many parts
FALL_POINTS = 0.05            # ... the last part this far below the best one warns
FALL_Z = 3.0                  # ... if the fall is also this many standard errors


# ------------------------------------------------------------------------ the states


@dataclass(frozen=True)
class StateInfo:
    """Per FSPA state: ``J`` (the automaton's energy), ``Jw`` (over the world's edges, or
    None for the whole table where it cannot be computed), final and trap flags. ``None``
    in a table: no final state is reachable from that state."""

    J: tuple[float | None, ...]
    Jw: tuple[float | None, ...] | None
    final: tuple[bool, ...]
    trap: tuple[bool, ...]
    J_none: float                 # the value a None of J counts as in a mean (1 + max)
    Jw_none: float | None

    @property
    def num_states(self) -> int:
        return len(self.J)

    def J_array(self) -> np.ndarray:
        """J as float64 ``[Q]``, None counted as 1 + the largest finite value."""
        return np.array([self.J_none if v is None else float(v) for v in self.J])

    def Jw_array(self) -> np.ndarray | None:
        if self.Jw is None or self.Jw_none is None:
            return None
        none = self.Jw_none
        return np.array([none if v is None else float(v) for v in self.Jw])

    def trap_at(self, q: np.ndarray) -> np.ndarray:
        """The trap flags of the states ``q`` (an array)."""
        return np.asarray(self.trap)[q]

    def end_energy(self) -> tuple[np.ndarray, str]:
        """``(float64 [Q], name)``: Jw if known, else J, with None counted as 1 + the
        largest finite value (the rewards' convention, ``Energy.trap_value``)."""
        jw = self.Jw_array()
        return (jw, "Jw") if jw is not None else (self.J_array(), "J")


DENSE_CODES = 1 << 22   # a decomposed automaton's J as one array up to this many codes


class ProductStateInfo(StateInfo):
    """The :class:`StateInfo` of a decomposed automaton: its per-state tables are computed
    per code (:class:`~tltlc.automata.product.StateVector`, ``ProductJ``), never built for
    every code; no Jw (a world search over one automaton)."""

    @property
    def num_states(self) -> int:
        return len(self.final)

    def J_array(self) -> Any:
        """J per code: an array for up to ``DENSE_CODES`` codes, else computed per look-up
        (a :class:`~tltlc.automata.product.StateVector`)."""
        fspa = self.final._fspa   # type: ignore[attr-defined]
        none = self.J_none

        def of(q: np.ndarray) -> np.ndarray:
            e = fspa.energy_of(q)
            return np.where(np.isfinite(e), e, none)

        if fspa.num_codes <= DENSE_CODES:
            return of(np.arange(fspa.num_codes, dtype=np.int64))
        return StateVector(of, fspa.num_codes)

    def Jw_array(self) -> None:
        return None

    def trap_at(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(self.trap[np.asarray(q)])  # type: ignore[call-overload]


def state_info(game) -> StateInfo:
    """The :class:`StateInfo` of a :class:`~tltlc.learn.runs.Game`. Jw comes from the
    task's world energy (cached on the task; None if the world search refuses)."""
    if isinstance(game.fspa, ProductFspa):
        fspa = game.fspa
        final, trap = fspa.final_mask, fspa.trap_mask
        final._fspa = fspa   # type: ignore[attr-defined]  # (J_array's automaton)
        return ProductStateInfo(game.energy.J, None, final, trap,   # type: ignore[arg-type]
                                float(game.energy.trap_value), None)
    Q = game.fspa.num_states
    J = tuple(game.energy.J.get(q) for q in range(Q))
    Jw: tuple[float | None, ...] | None = None
    Jw_none = None
    try:
        ew = game.task.world_energy()
        Jw, Jw_none = tuple(ew.J.get(q) for q in range(Q)), float(ew.trap_value)
    except TltlcError:
        pass
    return StateInfo(J, Jw, tuple(bool(x) for x in game.final),
                     tuple(bool(x) for x in game.trap), float(game.energy.trap_value), Jw_none)


def as_number(x: float) -> int | float:
    """A whole number as an int (JSON ``3``, not ``3.0``), else the float."""
    return int(x) if float(x).is_integer() else float(x)


def _num(x: float | None) -> int | float | None:
    return None if x is None else as_number(x)


def end_states(q: np.ndarray, info: StateInfo) -> list[dict]:
    """The histogram of the FSPA states in ``q`` (any shape), most frequent first (then by
    state): ``state``, ``count``, ``share``, ``J``, ``Jw``, ``final``, ``trap``."""
    q = np.asarray(q).reshape(-1)
    if q.size == 0:
        return []
    states, found = np.unique(q, return_counts=True)   # (a product's codes: no bincount)
    counts = dict(zip(states.tolist(), found.tolist(), strict=True))
    order = sorted(counts, key=lambda s: (-counts[s], s))
    return [{"state": int(s), "count": int(counts[s]), "share": int(counts[s]) / q.size,
             "J": _num(info.J[s]), "Jw": None if info.Jw is None else _num(info.Jw[s]),
             "final": bool(info.final[s]), "trap": bool(info.trap[s])} for s in order]


def format_end_state(row: Mapping, jw: bool = True) -> str:
    """One histogram entry as text: ``q1 (trap) 83%``, ``q0 J=4 Jw=4 15%`` (without Jw
    if ``jw`` is false: the run has no Jw table)."""
    if row["trap"]:
        what = "(trap)"
    elif row["final"]:
        what = "(final)"
    else:
        def show(v: object) -> str:
            return "-" if v is None else f"{v:g}"
        what = f"J={show(row['J'])}" + (f" Jw={show(row.get('Jw'))}" if jw else "")
    return f"q{row['state']} {what} {share_text(row['share'])}"


def share_text(x: float) -> str:
    """A share as a percentage: whole numbers, one decimal near 0 and 100 % (``99.7%``,
    ``0.2%``) so that a share is never shown as all or nothing when it is not."""
    p = 100 * x
    if 0 < p < 0.1:
        return "<0.1%"
    if 99.9 < p < 100:
        return ">99.9%"
    if 0 < x < 1 and (p < 1 or p > 99):
        return f"{p:.1f}%"
    return f"{p:.0f}%"


def best_energy(values: np.ndarray, start: float) -> dict:
    """``best_J``'s object from each seed's lowest energy ``values [S]``."""
    return {"mean": float(values.mean()), "min": _num(float(values.min())),
            "start": _num(start)}


# ------------------------------------------------------------------------ metrics.csv


def _mean(x: np.ndarray) -> float | None:
    """The mean of the finite entries (None if there are none)."""
    x = np.asarray(x, dtype=np.float64)
    ok = np.isfinite(x)
    k = int(ok.sum())
    return float(x[ok].sum() / k) if k else None


def _cell(x: float | int | None) -> str:
    return "" if x is None else f"{x:.6g}"


def metrics_header(energy_name: str) -> list[str]:
    return ["episode", "success_rate", "trap_share", f"mean_{energy_name}_end",
            "mean_shaped_return", "mean_entropy", "loss"]


def metrics_rows(curves: Mapping[str, np.ndarray], energy: np.ndarray, per_update: bool,
                 every: int = METRICS_EVERY) -> list[list[float | int | None]]:
    """One row per ``every`` episodes (the last one up to the last episode recorded), over
    all seeds: episode (the window's last, 1-based), success rate, trap share, mean energy
    at the episode's end, mean shaped return, mean entropy, loss (``per_update``, a
    loss per update as PPO's: the window's last update; else the window's mean, as
    Q-learning's; GAPS has none). A key that ``curves`` lacks
    (a run older than the diagnostics) gives empty cells."""
    outcome, last_q = curves["outcome"], curves["last_q"]
    E = outcome.shape[0]
    rows: list[list[float | int | None]] = []
    nothing = np.full(outcome.shape, np.nan, dtype=np.float32)
    ret = curves.get("shaped_return", nothing)
    ent = curves.get("entropy", nothing)
    loss = curves.get("loss", nothing)
    for lo in range(0, E, every):
        hi = min(E, lo + every)
        o = outcome[lo:hi]
        win_loss = loss[hi - 1] if per_update else loss[lo:hi]
        rows.append([hi, float((o == 1).mean()), float((o == -1).mean()),
                     float(energy[last_q[lo:hi]].mean()), _mean(ret[lo:hi]),
                     _mean(ent[lo:hi]), _mean(win_loss)])
    return rows


def metrics_csv(curves: Mapping[str, np.ndarray], energy: np.ndarray, energy_name: str,
                per_update: bool, every: int = METRICS_EVERY) -> bytes:
    """``metrics.csv``'s bytes (:func:`metrics_rows`; floats with 6 significant digits,
    empty cells where a number is absent, ``\\n`` line ends)."""
    lines = [",".join(metrics_header(energy_name))]
    for row in metrics_rows(curves, energy, per_update, every):
        lines.append(",".join([str(row[0])] + [_cell(x) for x in row[1:]]))
    return ("\n".join(lines) + "\n").encode("ascii")


# ------------------------------------------------------------------------ the warning


class StallWatch:
    """``tltlc train``'s stall warning. Once ``STALL_AFTER`` of the ``E`` episodes are done
    (checked at every round or chunk boundary after that), if no episode of any seed has
    succeeded and the trap share of the most recent ``w = ceil(E / 20)`` episodes exceeds
    that of the first ``w`` by at least ``STALL_MIN_RISE`` and ``STALL_Z`` standard errors
    (a two-proportion z-test over all seeds), :meth:`check` returns one line, once."""

    def __init__(self, E: int, S: int, cfg: TrainConfig) -> None:
        self.E, self.S, self.cfg = E, S, cfg
        self.w = max(1, math.ceil(E / 20))
        self.start = max(2 * self.w, math.ceil(STALL_AFTER * E))
        self.trap_cum = np.zeros(E + 1, dtype=np.int64)   # traps in episodes 0 .. e - 1
        self.upto = 0
        self.done = False

    def check(self, curves, e: int) -> str | None:
        """After episode ``e`` (episodes ``0 .. e - 1`` recorded in ``curves``)."""
        if self.done:
            return None
        o = curves.outcome[self.upto:e]
        if (o == 1).any():
            self.done = True           # a success: never a warning in this run
            return None
        self.trap_cum[self.upto + 1:e + 1] = self.trap_cum[self.upto] + \
            np.cumsum((o == -1).sum(axis=1))
        self.upto = e
        if e < self.start:
            return None
        w, n = self.w, self.w * self.S
        p1 = self.trap_cum[w] / n
        p2 = (self.trap_cum[e] - self.trap_cum[e - w]) / n
        pooled = (p1 + p2) / 2
        se = math.sqrt(max(pooled * (1 - pooled), 1e-12) * 2 / n)
        if p2 - p1 < STALL_MIN_RISE or (p2 - p1) / se < STALL_Z:
            return None
        self.done = True
        return stall_message(self.cfg, e, self.E, self.S, w, p1, p2)


def stall_message(cfg: TrainConfig, e: int, E: int, S: int, w: int, p1: float, p2: float
                  ) -> str:
    """The warning's one line: what was seen, and what to try for this configuration."""
    from .algos import algorithms

    tries = []
    terms = parse_reward(cfg.reward.terms)
    cost = cfg.algorithm.step_cost(cfg)
    togo = "togo" in terms   # its dead value keeps the trap below idling by itself
    if not togo and not cfg.reward.order and (cost > 0 or any(t in OURS for t in terms)):
        tries.append("order: true in train.yaml (the trap then pays less than idling, "
                     "docs/rewards.md)")
    if cost > 0 and not togo:
        from .config import settings

        name = next((k for k, st in settings().items()
                     if st.attrs.get(cfg.algo) == "step_cost"), "step_cost")
        tries.append(f"a smaller {name} in train.yaml (now {cost:g}: ending in "
                     "the trap early saves step costs)")
    if not togo:
        tries.append("the planner's time-to-go as the potential (--reward original+togo)")
    default = next(iter(algorithms().values()))
    if cfg.algo != default.name:
        tries.append(f"our {default.title} (--algo {default.name})")
    observation = cfg.observation.terms
    if observation != DEFAULT_OBSERVATION:
        tries.append("each agent observing its own services and the step (--observation "
                     f"{DEFAULT_OBSERVATION}, now {observation})")
    if "graph" in cfg.algorithm.reads and "clock" not in observation:
        tries.append(f"more memory (--memory, now {cfg.graph.memory})")
    tries.append("`tltlc evaluate RUN` and RUN/metrics.csv to see where episodes end")
    seeds = "the seed" if S == 1 else f"any of the {S} seeds"
    return (f"warning: no episode of {seeds} has succeeded in {e} of {E} episodes and the "
            f"trap share is rising ({100 * p1:.0f}% in episodes 1-{w}, {100 * p2:.0f}% in "
            f"{e - w + 1}-{e}); try " + "; ".join(tries))


# ------------------------------------------------------------------------ the fall


@dataclass(frozen=True)
class Tenth:
    """One part of a run's episodes (:func:`success_tenths`): episodes ``first .. last``
    (1-based, inclusive), the shares of them, over all seeds, that succeeded and that
    ended in the trap, and how many episodes (episodes × seeds) the shares are over."""

    first: int
    last: int
    success: float
    trap: float
    count: int


def success_tenths(outcome: np.ndarray, parts: int = FALL_TENTHS) -> list[Tenth]:
    """The training success and trap share of each of ``parts`` consecutive parts of the
    episodes (``outcome [E, S]``, curves.npz's: +1 success, -1 trap), part ``k`` holding
    episodes ``k E // parts .. (k + 1) E // parts - 1``, over all seeds. Empty for a run
    of fewer than ``parts`` episodes (a part would hold no episode)."""
    outcome = np.asarray(outcome)
    E = outcome.shape[0]
    if E < parts:
        return []
    out = []
    for k in range(parts):
        lo, hi = k * E // parts, (k + 1) * E // parts
        o = outcome[lo:hi]
        out.append(Tenth(lo + 1, hi, float((o == 1).mean()), float((o == -1).mean()),
                         int(o.size)))
    return out


def success_fall(curves: Mapping[str, np.ndarray]) -> str | None:
    """``tltlc train``'s warning at the end of a run whose sampling policy degraded: the
    last tenth of the episodes (curves.npz's ``outcome``, all seeds) succeeded more than
    :data:`FALL_POINTS` less often than the best tenth, and the fall is at least
    :data:`FALL_Z` standard errors (a two-proportion z-test, so that a short run's noise
    does not warn). One line naming both tenths' episodes and shares, or None (also for a
    run of fewer than ten episodes)."""
    tenths = success_tenths(curves["outcome"])
    if not tenths:
        return None
    last = tenths[-1]
    best = max(tenths, key=lambda t: t.success)   # the first of equally good ones
    fall = best.success - last.success
    if fall <= FALL_POINTS:
        return None
    pooled = (best.success * best.count + last.success * last.count) / \
        (best.count + last.count)
    se = math.sqrt(max(pooled * (1 - pooled), 1e-12) * (1 / best.count + 1 / last.count))
    if fall / se < FALL_Z:
        return None
    S = int(np.asarray(curves["outcome"]).shape[1])
    seeds = "the seed" if S == 1 else f"all {S} seeds"
    return (f"warning: training success fell from {100 * best.success:.1f}% (episodes "
            f"{best.first}-{best.last}, the best tenth) to {100 * last.success:.1f}% (episodes "
            f"{last.first}-{last.last}, the last tenth) over {seeds}, the trap share from "
            f"{100 * best.trap:.1f}% to {100 * last.trap:.1f}%: the sampling policy degraded "
            "after it had solved more often; policy.npz keeps each seed's best greedy "
            "snapshot, so compare `tltlc evaluate RUN`'s stochastic success and see "
            "docs/learning.md, \"Sampling collapse\"")
