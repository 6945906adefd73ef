"""results/gaps.md from the three sweeps of ``make gaps-study`` (issue 28).

    python experiments/gaps_study.py build/gaps build/gaps-suite build/gaps-fresh results/gaps.md

Reads each sweep's ``summary.json`` and ``summary.md`` (``tltlc sweep``'s output) and, for
the paper's GAPS on the suite, the committed results/suite.json (its ``gaps-paper`` and
``ppo-default`` columns: the same tasks and seeds). Writes the headline tables (the paper's
task, configuration by configuration; the suite, task by task; the fresh seeds), then the
three summaries whole. No time and no path outside the repository: the same sweeps give
the same bytes.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def count(r: dict, seeds: int) -> str:
    return f"{r['count']}/{seeds}"


def steps(c: dict) -> str:
    s = c.get("greedy_mean_steps_success")
    return "–" if s is None else f"{s:.2f}"


def table_paper(summary: dict) -> list[str]:
    (task,) = summary["tasks"]
    seeds = summary["seeds"]["count"]
    out = [f"Optimal makespan {task['optimal_makespan']}, horizon {task['horizon']}; "
           f"{seeds} seeds ({summary['seeds']['first']}-"
           f"{summary['seeds']['first'] + seeds - 1}) × {summary['episodes']} episodes.", "",
           "| configuration | optimal | Wilson 95 % | greedy success | greedy steps "
           "(successes) | training episodes that succeeded |",
           "|---|---:|---|---:|---:|---:|"]
    for c in task["configs"]:
        r = c["optimal_rate"]
        lo, hi = r["wilson95"]
        out.append(f"| `{c['name']}` | {count(r, seeds)} = {100 * r['value']:.1f} % | "
                   f"{100 * lo:.1f} – {100 * hi:.1f} % | "
                   f"{100 * c['greedy_success_rate']['value']:.1f} % | {steps(c)} | "
                   f"{100 * c['training']['success']:.1f} % |")
    return out


def table_suite(summary: dict, suite: dict) -> list[str]:
    seeds, their_seeds = summary["seeds"]["count"], suite["seeds"]["count"]
    theirs = {t["name"]: {c["name"]: c for c in t["configs"]} for t in suite["tasks"]}
    out = ["| task (optimum) | GAPS's defaults: optimal | greedy success | greedy steps "
           "(successes) | the paper's GAPS (results/suite.md) | PPO, the default recipe "
           "(results/suite.md) |", "|---|---:|---:|---:|---:|---:|"]
    for t in summary["tasks"]:
        (c,) = t["configs"]
        other = theirs.get(t["name"], {})
        paper = other.get("gaps-paper")
        ppo = other.get("ppo-default")
        out.append(
            f"| {t['name']} ({t['optimal_makespan']}) | "
            f"{count(c['optimal_rate'], seeds)} = {100 * c['optimal_rate']['value']:.1f} % | "
            f"{100 * c['greedy_success_rate']['value']:.1f} % | {steps(c)} | "
            + (f"{count(paper['optimal_rate'], their_seeds)}" if paper else "–") + " | "
            + (f"{count(ppo['optimal_rate'], their_seeds)}" if ppo else "–") + " |")
    return out


def seeds_of(summary: dict) -> str:
    first = summary["seeds"]["first"]
    return f"{first}-{first + summary['seeds']['count'] - 1}"


def main(argv: list[str]) -> int:
    if len(argv) != 4:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    study, suite_dir, fresh_dir, out = (Path(a) for a in argv)
    s_study = json.loads((study / "summary.json").read_text())
    s_suite = json.loads((suite_dir / "summary.json").read_text())
    s_fresh = json.loads((fresh_dir / "summary.json").read_text())
    committed = json.loads((ROOT / "results" / "suite.json").read_text())
    (fresh_task,) = s_fresh["tasks"]
    (fresh,) = fresh_task["configs"]
    fr = fresh["optimal_rate"]
    lines = [
        "# GAPS made to learn: the sensitivity study (issue 28)", "",
        "Written by `make gaps-study` (experiments/gaps_study.py) from three sweeps: "
        "experiments/gaps.sweep.yaml (the paper's task, one setting changed at a time around "
        "the paper's GAPS and around GAPS's defaults), experiments/gaps-suite.sweep.yaml (GAPS's "
        "defaults on the task suite) and experiments/gaps-fresh.sweep.yaml (GAPS's defaults on "
        "fresh seeds). What the figures mean: docs/learning.md, \"GAPS's defaults\". Learning "
        "curves: [gaps-curves.png](gaps-curves.png).", "",
        "## Headline: `tltlc train --algo gaps` on fresh seeds", "",
        f"On the paper's task, seeds {s_fresh['seeds']['first']}-"
        f"{s_fresh['seeds']['first'] + s_fresh['seeds']['count'] - 1} (the defaults were chosen "
        f"on seeds {seeds_of(s_study)}): **{count(fr, s_fresh['seeds']['count'])} = "
        f"{100 * fr['value']:.1f} % optimal** (Wilson 95 % {100 * fr['wilson95'][0]:.1f} – "
        f"{100 * fr['wilson95'][1]:.1f} %), greedy success "
        f"{100 * fresh['greedy_success_rate']['value']:.1f} %, greedy steps {steps(fresh)} "
        f"(optimum {fresh_task['optimal_makespan']}).", "",
        f"## The paper's task, one change at a time (seeds {seeds_of(s_study)})", "",
        *table_paper(s_study), "",
        f"## GAPS's defaults on the task suite (seeds {seeds_of(s_suite)})", "",
        *table_suite(s_suite, committed), "",
        "## The three summaries", "",
    ]
    text = "\n".join(lines) + "\n"
    for folder in (study, suite_dir, fresh_dir):   # their headings two levels down
        body = (folder / "summary.md").read_text()
        text += "\n" + "".join("##" + line if line.startswith("#") else line
                               for line in body.splitlines(keepends=True))
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(out.suffix + ".tmp")
    tmp.write_text(text)
    tmp.replace(out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
