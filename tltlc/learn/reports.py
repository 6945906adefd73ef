"""Evaluation reports side by side, and the Wilson interval of their rates."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

Z95 = 1.959963984540054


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


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f}%"


def format_reports(reports: Sequence[dict], labels: Sequence[str] | None = None) -> str:
    """Several reports as one table: one column per report, one row per figure."""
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
    return "\n".join(lines)
