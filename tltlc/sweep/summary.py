"""A sweep's summary: per task, the configurations side by side with the figures of
``tltlc evaluate`` and the settings in which they differ.

``OUT/summary.json`` (``tltlc.sweep.summary``, version 1) holds the figures only: its bytes
depend on the sweep file, the inputs and the seeds, never on the executor, the shards, the
machine or the time. ``OUT/summary.md`` is the same as tables, and ends with the timing of
the runs (read from ``OUT/timing.json``, written when each run trained), the one part that
differs between machines.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..learn.records import Report
from ..learn.reports import differing_settings, newcombe
from .progress import clock
from .spec import Sweep

SUMMARY_FORMAT = "tltlc.sweep.summary"
TIMING_FORMAT = "tltlc.sweep.timing"
VERSION = 1
# the figures of a report that the summary keeps (report.json, docs/learning.md)
FIGURES = ("optimal_rate", "greedy_success_rate", "greedy_trap_rate", "greedy_mean_steps",
           "greedy_mean_steps_success", "stochastic_success_rate", "robustness")


@dataclass(frozen=True)
class Entry:
    """One evaluated run: its task and configuration, its report and its settings
    (:func:`~tltlc.learn.reports.run_settings`)."""

    task: str
    config: str
    report: Report
    settings: dict[str, str]
    training: dict[str, Any] | None = None   # training_outcomes of the run's curves

    @property
    def run(self) -> str:
        return f"{self.task}/{self.config}"


LAST_SHARE = 0.1       # the "last tenth" of the training episodes
MIN_END_SHARE = 0.01   # end states shown: those of at least this share


def training_outcomes(curves: Path) -> dict[str, Any]:
    """What the training episodes did (``curves.npz``): the share of all episodes that
    succeeded and that entered the trap, and where the last tenth ended (FSPA state and
    share, the largest first, those of at least 1 %; rounded to 4 digits)."""
    with np.load(curves, allow_pickle=False) as c:
        oc, lq = c["outcome"], c["last_q"]
    tail = lq[-max(1, int(len(lq) * LAST_SHARE)):].ravel().astype(np.int64)
    h = np.bincount(tail, minlength=int(tail.max()) + 1) / tail.size
    ends = sorted(((q, float(v)) for q, v in enumerate(h) if v >= MIN_END_SHARE),
                  key=lambda x: (-x[1], x[0]))
    return {"episodes": int(oc.size), "success": round(float((oc == 1).mean()), 4),
            "trap": round(float((oc == -1).mean()), 4),
            "last_tenth_ends": [[q, round(v, 4)] for q, v in ends]}


def _comparisons(sweep: Sweep, mine: Sequence[Entry]) -> list[dict[str, Any]]:
    by: dict[str, Any] = {e.config: e.report.get("optimal_rate") or {} for e in mine}
    out = []
    for a, b in sweep.report.compare:
        ra, rb = by.get(a), by.get(b)
        if not ra or not rb:
            continue
        na, nb = int(ra.get("count", 0)), int(rb.get("count", 0))
        sa = next(e.report["seeds"] for e in mine if e.config == a)
        sb = next(e.report["seeds"] for e in mine if e.config == b)
        lo, hi = newcombe(na, sa, nb, sb)
        out.append({"a": a, "b": b, "difference": na / sa - nb / sb, "newcombe95": [lo, hi]})
    return out


def _target(sweep: Sweep, mine: Sequence[Entry]) -> dict[str, Any] | None:
    if sweep.report.target is None:
        return None
    conf, bound = sweep.report.target
    e = next((e for e in mine if e.config == conf), None)
    if e is None:
        return None
    rate: Any = e.report.get("optimal_rate") or {}   # (None: the optimum is not known)
    lo = rate.get("wilson95", [0.0])[0]
    return {"config": conf, "lower_bound": bound, "wilson_low": lo, "met": lo >= bound}


def summary_json(sweep: Sweep, entries: Sequence[Entry]) -> dict[str, Any]:
    """The summary as a JSON object (deterministic: no paths outside OUT, no times)."""
    tasks = []
    for task in sweep.tasks:
        mine = [e for e in entries if e.task == task.name]
        differ = differing_settings([e.settings for e in mine]) if len(mine) > 1 else []
        first = mine[0] if mine else None
        tasks.append({
            "name": task.name,
            "spec": first.settings.get("spec") if first else None,
            "world": first.settings.get("world") if first else None,
            "optimal_makespan": first.report.get("optimal_makespan") if first else None,
            "horizon": first.report.get("horizon") if first else None,
            "settings_that_differ": differ,
            "configs": [{
                "name": e.config,
                "run": e.run,
                "algo": e.report.get("algo"),
                "reward": e.report.get("reward"),
                "seeds": e.report.get("seeds"),
                **{k: e.report.get(k) for k in FIGURES},
                "training_trap_share": (e.report.get("trap_share") or {}).get("training"),
                "reference": dict(sweep.report.reference).get(e.config),
                "training": e.training,
                "settings": {k: e.settings.get(k) for k in differ},
            } for e in mine],
            "comparisons": _comparisons(sweep, mine),
            "target": _target(sweep, mine),
        })
    return {"format": SUMMARY_FORMAT, "version": VERSION, "sweep": sweep.path.name,
            "seeds": {"count": sweep.seeds, "first": sweep.first_seed},
            "episodes": sweep.episodes, "evaluation_episodes": sweep.eval_episodes,
            "report": {"title": sweep.report.title, "text": sweep.report.text,
                       "reference": sweep.report.reference_name},
            "tasks": tasks}


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.1f} %"


def _num(x: float | None, digits: int = 2) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def _time(seconds: float) -> str:
    """Seconds, one format for a whole column (a table mixing 527.4 s and 0:10:46 reads
    badly and sorts worse)."""
    return f"{seconds:.1f} s"


def _cell(text: Any) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _ends(t: dict | None) -> str:
    if not t:
        return "–"
    return ", ".join(f"{q}: {v:.2f}" for q, v in t["last_tenth_ends"])


def _rows(configs: list[dict], reference: str | None = None) -> list[tuple[str, list[str]]]:
    def rate(c: dict, key: str) -> str:
        r = c.get(key) or {}
        return f"{r.get('count')}/{c.get('seeds')} = {_pct(r.get('value'))}"

    def wilson(c: dict) -> str:
        lo, hi = (c.get("optimal_rate") or {}).get("wilson95", (None, None))
        return f"{_pct(lo)} – {_pct(hi)}"

    ref = [(reference, [_pct(c.get("reference")) for c in configs])] if reference else []
    return ref + [
        ("optimal", [rate(c, "optimal_rate") for c in configs]),
        ("Wilson 95 %", [wilson(c) for c in configs]),
        ("greedy success", [rate(c, "greedy_success_rate") for c in configs]),
        ("greedy trap share", [_pct(c.get("greedy_trap_rate")) for c in configs]),
        ("greedy steps (mean)", [_num(c.get("greedy_mean_steps")) for c in configs]),
        ("greedy steps (success)", [_num(c.get("greedy_mean_steps_success"))
                                    for c in configs]),
        ("stochastic success", [_pct(c.get("stochastic_success_rate")) for c in configs]),
        ("training trap share (last tenth)", [_pct(c.get("training_trap_share"))
                                              for c in configs]),
        ("training: success / trap (all episodes)",
         [f"{_pct((c.get('training') or {}).get('success'))} / "
          f"{_pct((c.get('training') or {}).get('trap'))}" for c in configs]),
        ("training: last tenth ended in (FSPA state: share)",
         [_ends(c.get("training")) for c in configs]),
    ]


def summary_markdown(summary: dict[str, Any], timing: dict[str, Any] | None = None) -> str:
    """The summary as Markdown: a table per task, then the timing (``timing.json``)."""
    s = summary
    seeds = s["seeds"]
    last = seeds["first"] + seeds["count"] - 1
    k = s["evaluation_episodes"]
    rep = s.get("report") or {}
    lines = [f"# {rep['title']}" if rep.get("title") else f"# Sweep `{s['sweep']}`", ""]
    if rep.get("text"):
        lines += [rep["text"].strip(), ""]
    lines += [f"Sweep `{s['sweep']}`: {seeds['count']} seeds ({seeds['first']}-{last}) × "
              f"{s['episodes']} episodes per run; each run is `<task>/<configuration>/`, a "
              "run folder as `tltlc train` writes it, evaluated as `tltlc evaluate "
              f"--episodes {k}` does (its `report.json`). Optimal: the greedy deployment "
              "rollout reaches the goal within the planner's optimal makespan; intervals are "
              f"Wilson 95 %; stochastic success: {k} rollouts per seed. Training: the share "
              "of all training episodes that succeeded and that entered the trap, and where "
              "the last tenth of them ended (FSPA state: share, the states of the task's "
              "`fspa.json`). `summary.json` holds the same figures as numbers.", ""]
    for task in s["tasks"]:
        configs = task["configs"]
        lines += [f"## {task['name']}", "",
                  f"Spec {task['spec']}, world {task['world']}; optimal makespan "
                  f"{task['optimal_makespan'] if task['optimal_makespan'] is not None else '–'}"
                  f", horizon {task['horizon']}.", ""]
        if not configs:
            continue
        rows = _rows(configs, rep.get("reference"))
        rows += [(f"{key} (differs)", [_cell(c["settings"].get(key, "–")) for c in configs])
                 for key in task["settings_that_differ"]]
        lines.append("| | " + " | ".join(_cell(c["name"]) for c in configs) + " |")
        lines.append("|---|" + "---:|" * len(configs))
        lines += ["| " + name + " | " + " | ".join(cells) + " |" for name, cells in rows]
        differ = task["settings_that_differ"]
        lines += ["", "Settings that differ: " + (", ".join(f"`{d}`" for d in differ)
                                                   if differ else "none") + ".", ""]
        for c in task.get("comparisons") or []:
            lo, hi = c["newcombe95"]
            lines += [f"- optimal rate, `{_cell(c['a'])}` − `{_cell(c['b'])}`: "
                      f"{100 * c['difference']:+.1f} points, Newcombe 95 % interval "
                      f"[{100 * lo:+.1f}, {100 * hi:+.1f}]"]
        tg = task.get("target")
        if tg:
            lines += [f"- target: `{_cell(tg['config'])}`'s Wilson 95 % lower bound "
                      f"{_pct(tg['wilson_low'])} against {_pct(tg['lower_bound'])}: "
                      + ("met" if tg["met"] else "**NOT MET**")]
        if task.get("comparisons") or tg:
            lines.append("")
    lines += timing_markdown(timing)
    return "\n".join(lines).rstrip("\n") + "\n"


def timing_markdown(timing: dict[str, Any] | None) -> list[str]:
    runs = (timing or {}).get("runs") or {}
    lines = ["## Timing", "",
             "Measured when each run trained (`timing.json`; a run resumed in several calls "
             "adds them up; reused runs add nothing). Not part of the figures: it depends on "
             "the machine, the executor and the shards. The set-up is the world searches "
             "before the first episode, cached in `setup/` for every run of the task: "
             "*computed* (and cached), read from the *cache*, *cache+computed* (part of it), "
             "or *uncached* (too quick to be worth a file).", ""]
    if not runs:
        return lines + ["No run was trained by this tool's sweeps.", ""]
    lines += ["| run | wall time | set-up | set-up from | training loop | CPU time | calls "
              "| executor | shards |",
              "|---|---:|---:|---|---:|---:|---:|---|---:|"]
    total = 0.0
    for name, t in runs.items():
        total += float(t.get("wall_seconds", 0.0))
        setup = _time(t["setup_seconds"]) if "setup_seconds" in t else "–"
        came = t.get("setup_from")
        came = ", ".join(str(x) for x in came) if isinstance(came, list) and came else "–"
        lines.append(f"| {_cell(name)} | {_time(t.get('wall_seconds', 0.0))} "
                     f"| {setup} | {_cell(came)} "
                     f"| {_time(t.get('train_seconds', 0.0))} "
                     f"| {_time(t.get('cpu_seconds', 0.0))} | {t.get('calls', 0)} "
                     f"| {_cell(t.get('executor', '–'))} | {_cell(t.get('shards', '–'))} |")
    lines += ["", f"All runs: {_time(total)} ({clock(total)}) of wall time (training and "
                  "evaluation).", ""]
    return lines
