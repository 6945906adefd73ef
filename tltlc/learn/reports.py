"""Evaluation reports side by side, the settings in which runs differ, and the Wilson
interval of their rates."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

from .diagnostics import TOP_STATES, format_end_state

Z95 = 1.959963984540054
SHOWN = ("algo", "reward", "seeds", "episodes")   # settings the table has rows for


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n`` (95 % by default)."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    d = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / d
    half = z / d * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return (lo, hi)


def newcombe(k1: int, n1: int, k2: int, n2: int) -> tuple[float, float]:
    """Newcombe's hybrid score interval (method 10) of ``k1/n1 - k2/n2``, from the two
    Wilson intervals (95 %)."""
    p1, p2 = k1 / n1, k2 / n2
    l1, u1 = wilson(k1, n1)
    l2, u2 = wilson(k2, n2)
    d = p1 - p2
    return (d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2),
            d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2))


SPEC_FILES = ("spec", "world")   # settings compared by file name and content hash


def run_settings(meta: dict) -> dict[str, str]:
    """The training settings of a run (its ``config.json``, read by
    :func:`~tltlc.learn.runs.read_run`) as comparable text: the spec and the world by file
    name and the first 12 hex digits of their SHA-256 (where they lie is no setting)."""
    cfg = meta.get("config") or {}
    sha = meta.get("sha256") or {}
    out: dict[str, str] = {}
    for key, value in cfg.items():
        if key in SPEC_FILES and value is not None:
            digest = str(sha.get(key) or "")[:12]
            out[key] = f"{Path(str(value)).name} ({digest})" if digest else Path(str(value)).name
        elif isinstance(value, str):
            out[key] = value
        else:
            out[key] = json.dumps(value, sort_keys=True, ensure_ascii=False)
    return out


def differing_settings(settings: Sequence[dict[str, str]]) -> list[str]:
    """The keys whose values are not the same in all of ``settings`` (in their order; a key
    one run lacks counts as differing)."""
    keys: list[str] = []
    for s in settings:
        keys += [k for k in s if k not in keys]
    return [k for k in keys if len({s.get(k, "-") for s in settings}) > 1]


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f}%"


def format_reports(reports: Sequence[dict], labels: Sequence[str] | None = None,
                   settings: Sequence[dict[str, str]] | None = None) -> str:
    """Several reports as one table: one column per report, one row per figure. With the
    runs' ``settings`` (:func:`run_settings`) and several reports, the table ends with the
    settings that differ: a line naming them, and one row each for those not shown above."""
    if labels is None:
        labels = [Path(r["run"]).name for r in reports]
    rows: list[tuple[str, list[str]]] = [
        ("learner", [r["algo"] for r in reports]),
        ("reward", [r["reward"] for r in reports]),
        ("seeds", [str(r["seeds"]) for r in reports]),
        ("episodes", [str(r["episodes_trained"]) for r in reports]),
        ("optimal rate", [_pct(r["optimal_rate"]["value"]) for r in reports]),
        ("  Wilson 95%", ["[" + ", ".join(_pct(x) for x in r["optimal_rate"]["wilson95"]) + "]"
                          for r in reports]),
        ("greedy success", [_pct(r["greedy_success_rate"]["value"]) for r in reports]),
        ("stochastic success", [_pct(r["stochastic_success_rate"]) for r in reports]),
        ("greedy steps (success)", ["-" if r["greedy_mean_steps_success"] is None
                                    else f"{r['greedy_mean_steps_success']:.2f}"
                                    for r in reports]),
        ("optimal makespan", [str(r["optimal_makespan"]) for r in reports]),
        ("robustness mean", [f"{r['robustness']['mean']:.3f}" for r in reports]),
        ("robustness > 0", [_pct(r["robustness"]["positive"]) for r in reports]),
    ]
    rows += _diagnostic_rows(reports)
    differ: list[str] | None = None
    if settings is not None and len(settings) > 1:
        differ = differing_settings(settings)
        rows += [(f"{k} (differs)", [s.get(k, "-") for s in settings])
                 for k in differ if k not in SHOWN]
    head = [""] + list(labels)
    table = [head] + [[name] + cells for name, cells in rows]
    widths = [max(len(row[c]) for row in table) for c in range(len(head))]
    lines = []
    for k, row in enumerate(table):
        cells = [row[0].ljust(widths[0])]
        cells += [x.rjust(w) for x, w in zip(row[1:], widths[1:], strict=True)]
        lines.append("  ".join(cells).rstrip())
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    if differ is not None:
        lines.append("settings that differ: " + (", ".join(differ) if differ else "none"))
    return "\n".join(lines)


def _ends(states: Sequence[dict] | None, jw: bool, top: int = TOP_STATES) -> list[str]:
    shown = [format_end_state(row, jw) for row in (states or [])[:top]]
    return shown + [""] * (top - len(shown))


def _best(best: dict | None) -> str:
    if not best:
        return "-"
    return f"{best['mean']:.2f} (min {best['min']:g}, start {best['start']:g})"


def _diagnostic_rows(reports: Sequence[dict]) -> list[tuple[str, list[str]]]:
    """Where the episodes end (docs/learning.md, "Diagnostics"): the top end states of the
    greedy rollouts and of the last tenth of training, one per line; trap shares; the
    lowest J (and Jw) reached. Reports without them (older report.json) show ``-``."""
    if not any("end_states" in r for r in reports):
        return []
    jw = [r.get("best_Jw") is not None for r in reports]
    greedy = [_ends(r.get("end_states"), k) for r, k in zip(reports, jw, strict=True)]
    train = [_ends((r.get("training_end_states") or {}).get("states"), k)
             for r, k in zip(reports, jw, strict=True)]
    share = [r.get("trap_share") or {} for r in reports]
    rows: list[tuple[str, list[str]]] = [
        ("greedy trap share", [_pct(x.get("greedy")) for x in share]),
    ]
    for k in range(TOP_STATES):
        rows.append(("greedy ends in" if k == 0 else "", [g[k] for g in greedy]))
    rows.append(("best J reached (mean)", [_best(r.get("best_J")) for r in reports]))
    if any(jw):
        rows.append(("best Jw reached (mean)", [_best(r.get("best_Jw")) for r in reports]))
    rows.append(("training trap share", [_pct(x.get("training")) for x in share]))
    for k in range(TOP_STATES):
        rows.append(("training ends in" if k == 0 else "", [t[k] for t in train]))
    tails = [(r.get("training_end_states") or {}).get("episodes") for r in reports]
    rows.append(("  (training episodes)", ["-" if t is None else f"{t[0]}-{t[1]}"
                                           for t in tails]))
    # continuation lines that no report fills are left out
    return [(name, cells) for name, cells in rows if name or any(cells)]
