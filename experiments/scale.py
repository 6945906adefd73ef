"""The scale suite's targets (issue 24, item 5): every task of specs/scale/scale.json trained
with ``tltlc train --seeds 32`` and nothing else (the default recipe), evaluated with
``tltlc evaluate``, and measured against the targets:

- greedy success >= 90 % of the seeds,
- mean greedy makespan of the successes <= 1.25 x the optimum (or its lower bound:
  specs/scale/scale.json, computed sub-team by sub-team by experiments/scale_optima.py),
- peak memory <= 4 GiB (the largest sum of the resident sets of the training's process
  tree, sampled every 0.2 s from /proc),
- <= 10 minutes of wall time per task (training and evaluation) on this machine.

Writes results/scale.md and results/scale.json (``make scale``). Each run's folder is
build/scale/<task>; ``--resume`` keeps a folder whose report.json is there.

    python experiments/scale.py [--out build/scale] [--results results] [--resume] [NAME ...]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGETS = {"success": 0.90, "makespan_ratio": 1.25, "memory_gib": 4.0, "minutes": 10.0}
SEEDS = 32


def _tree_rss(pid: int) -> int:
    """Bytes resident in ``pid`` and all its descendants (from /proc)."""
    children: dict[int, list[int]] = {}
    rss: dict[int, int] = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as fh:
                parts = fh.read().rsplit(")", 1)[1].split()
            ppid = int(parts[1])
            with open(f"/proc/{d}/statm") as fh:
                pages = int(fh.read().split()[1])
        except (OSError, ValueError, IndexError):
            continue
        children.setdefault(ppid, []).append(int(d))
        rss[int(d)] = pages * os.sysconf("SC_PAGE_SIZE")
    total, todo = 0, [pid]
    while todo:
        p = todo.pop()
        total += rss.get(p, 0)
        todo.extend(children.get(p, []))
    return total


def run_measured(cmd: list[str], log: Path) -> tuple[int, float, int]:
    """(exit code, seconds, peak bytes of the process tree)."""
    t0 = time.perf_counter()
    with open(log, "ab") as fh:
        proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, cwd=ROOT)
        peak = 0
        while proc.poll() is None:
            peak = max(peak, _tree_rss(proc.pid))
            time.sleep(0.2)
    return proc.returncode, time.perf_counter() - t0, peak


def _tltlc() -> list[str]:
    return [sys.executable, "-m", "tltlc"]


def measure(task: dict, out: Path, resume: bool) -> dict:
    run = out / task["name"]
    report_path = run / "report.json"
    log = out / f"{task['name']}.log"
    done = out / f"{task['name']}.measure.json"
    if resume and report_path.exists() and done.exists():
        return json.loads(done.read_text())
    if run.exists():
        subprocess.run(["rm", "-rf", str(run)], check=True)
    log.write_text("")
    train = _tltlc() + ["train", "--spec", task["spec"], "--world", task["world"],
                        "--seeds", str(SEEDS), "--out", str(run), "--quiet"]
    rc, t_train, peak_train = run_measured(train, log)
    row: dict = {"name": task["name"], "train_rc": rc, "train_seconds": round(t_train, 1),
                 "peak_bytes": peak_train}
    if rc == 0:
        ev = _tltlc() + ["evaluate", str(run), "--episodes", "20"]
        rc2, t_eval, peak_eval = run_measured(ev, log)
        row.update(evaluate_rc=rc2, evaluate_seconds=round(t_eval, 1),
                   peak_bytes=max(peak_train, peak_eval))
        if rc2 == 0:
            rep = json.loads(report_path.read_text())
            row["report"] = {k: rep.get(k) for k in (
                "greedy_success_rate", "greedy_mean_steps_success", "stochastic_success_rate",
                "greedy_trap_rate", "optimal_makespan", "optimal_rate", "time_to_go")}
            cfg = json.loads((run / "config.json").read_text())
            row["game"] = cfg.get("game")
            row["observation"] = cfg["config"].get("observation")
            row["config"] = {k: cfg["config"].get(k) for k in ("togo", "togo_share",
                                                                "ppo_lambda", "episodes")}
    done.write_text(json.dumps(row, indent=1))
    return row


def verdicts(task: dict, row: dict) -> dict:
    ref = task.get("optimum") or task.get("lower_bound")
    rep = row.get("report") or {}
    succ = (rep.get("greedy_success_rate") or {}).get("value")
    steps = rep.get("greedy_mean_steps_success")
    ratio = steps / ref if steps is not None and ref else None
    gib = row["peak_bytes"] / 2**30
    minutes = (row["train_seconds"] + row.get("evaluate_seconds", 0.0)) / 60
    return {"success": succ, "ratio": ratio, "gib": gib, "minutes": minutes,
            "ok": {"success": succ is not None and succ >= TARGETS["success"],
                   "ratio": ratio is not None and ratio <= TARGETS["makespan_ratio"],
                   "memory": gib <= TARGETS["memory_gib"],
                   "time": minutes <= TARGETS["minutes"]}}


def markdown(tasks: list[dict], rows: list[dict]) -> str:
    def mark(ok: bool) -> str:
        return "yes" if ok else "**no**"

    lines = ["# The scale suite: the default recipe on teams of 6 to 12 robots", "",
             "`make scale` (experiments/scale.py): every task of "
             "[specs/scale/](../specs/scale/README.md) trained with `tltlc train --seeds "
             f"{SEEDS}` and no other flag, then `tltlc evaluate RUN --episodes 20`. The "
             "optimum (or lower bound) is specs/scale/scale.json's, computed sub-team by "
             "sub-team (experiments/scale_optima.py). Targets: greedy success >= 90 %, "
             "mean greedy makespan of the successes <= 1.25 x the optimum, peak memory "
             "<= 4 GiB (the training's process tree), <= 10 minutes per task.", "",
             f"Machine: {platform.machine()}, {os.cpu_count()} CPUs, Python "
             f"{platform.python_version()}.", "",
             "| task | agents | grid | joint tuples | optimum | automaton | time-to-go | "
             "observation | greedy success | makespan (successes) | ratio | peak memory | "
             "minutes | targets met |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for task, row in zip(tasks, rows, strict=True):
        v = verdicts(task, row)
        ref = task.get("optimum") or task.get("lower_bound")
        kind = "" if task.get("optimum") else " (lower bound)"
        game = row.get("game") or {}
        comps = game.get("components")
        automaton = (f"{len(comps)} components ({', '.join(map(str, comps))} states)"
                     if comps else f"one, {game.get('fspa_states', '-')} states")
        rep = row.get("report") or {}
        steps = rep.get("greedy_mean_steps_success")
        ok = v["ok"]
        met = sum(ok.values())
        lines.append(
            f"| {task['name']} | {task['agents']} | {task['grid']} | "
            f"{task['joint_tuples']:.2e} | {ref}{kind} | {automaton} | "
            f"{(row.get('config') or {}).get('togo', '-')} | {row.get('observation', '-')} | "
            + (f"{100 * v['success']:.1f} % ({mark(ok['success'])})" if v["success"] is not None
               else f"failed (train rc {row['train_rc']})")
            + f" | {'-' if steps is None else f'{steps:.2f}'} | "
            + (f"{v['ratio']:.3f} ({mark(ok['ratio'])})" if v["ratio"] is not None else "-")
            + f" | {v['gib']:.2f} GiB ({mark(ok['memory'])}) | "
            f"{v['minutes']:.1f} ({mark(ok['time'])}) | {met} of 4 |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*")
    ap.add_argument("--out", default="build/scale")
    ap.add_argument("--results", default="results")
    ap.add_argument("--resume", action="store_true")
    a = ap.parse_args(argv)
    tasks = json.loads((ROOT / "specs/scale/scale.json").read_text())
    if a.names:
        tasks = [t for t in tasks if t["name"] in a.names]
    out = ROOT / a.out
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for t in tasks:
        print(f"scale: {t['name']} ...", file=sys.stderr, flush=True)
        rows.append(measure(t, out, a.resume))
        v = verdicts(t, rows[-1])
        print(f"scale: {t['name']}: {v}", file=sys.stderr, flush=True)
    text = markdown(tasks, rows)
    res = ROOT / a.results
    res.mkdir(exist_ok=True)
    if not a.names:
        (res / "scale.md").write_text(text)
        (res / "scale.json").write_text(json.dumps(
            {"targets": TARGETS, "seeds": SEEDS,
             "tasks": [{**t, "measured": r, "verdicts": verdicts(t, r)}
                       for t, r in zip(tasks, rows, strict=True)]}, indent=1) + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
