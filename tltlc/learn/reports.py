"""Evaluation reports: ``report.json`` read back and checked against its run, reports side
by side, the settings in which runs differ, and the Wilson interval of their rates.

A report of version 2 records what it was computed from: its run's id (``run_id``, of the
run's ``config.json``) and the fingerprints of the ``policy.npz`` and ``curves.npz`` it read
(:func:`~tltlc.learn.runs.npz_fingerprint`), and the sha256 of its own content
(``content_sha256``, :func:`report_digest`). Version 3 adds ``optimal_reason`` (why
``optimal_makespan`` is null) and lets ``optimal_rate`` and each seed's ``optimal`` be null
where the optimum is not known (the planner's search did not fit: docs/formats.md,
"report.json"). :func:`read_report` refuses a report of another run and one that lacks a key
of its version, and reads versions 1 and 2; :func:`report_is_current` says whether it is
still the evaluation of the files in the run folder, unedited (the sweep reuses only such a
report, of the current version).
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, cast

from ..artifacts import load_json_file, sha256_bytes
from ..errors import ArtifactError
from ..limits import clip
from .diagnostics import TOP_STATES, format_end_state
from .records import PER_SEED_KEYS, REPORT_KEYS, Rate, Report, RunMeta
from .runs import OldRunWarning, npz_fingerprint, writer_of

REPORT_FORMAT = "tltlc.report"
REPORT_VERSION = 3
REPORT_VERSIONS = (1, 2, 3)
# the keys a report of version 3 has and one of version 2 lacks (records.Report holds every
# key of version 3, in the order evaluate writes them)
NEW_IN_3 = ("optimal_reason", "makespan_lower_bound", "time_to_go")
REPORT_FILES = ("policy.npz", "curves.npz")   # the run files a report is computed from
UNSIGNED = ("run", "content_sha256")   # not in the digest: where the run lies is no result


def report_digest(report: Mapping[str, Any]) -> str:
    """The sha256 of the canonical JSON of ``report`` without :data:`UNSIGNED` keys."""
    body = {k: v for k, v in report.items() if k not in UNSIGNED}
    return sha256_bytes(json.dumps(body, sort_keys=True, ensure_ascii=False,
                                   allow_nan=False, separators=(",", ":")).encode("utf-8"))


def report_files(run: Path) -> dict[str, str | None]:
    """The fingerprints of the files of ``run`` that a report is computed from (None for
    one that is absent: a run without curves.npz)."""
    return {name: npz_fingerprint(run / name) if (run / name).exists() else None
            for name in REPORT_FILES}


def read_report(path: Path, meta: RunMeta | None = None) -> Report:
    """``report.json`` at ``path``, checked: its format and version; from version 2 every
    key of its version (and every key of each ``per_seed`` row; a missing one is an error
    naming it) and, with the run's ``config.json`` as ``meta``, that it is this run's report
    (the same run id). A report of version 2 is read as it is (it lacks
    ``optimal_reason``); one of version 1 with an :class:`~tltlc.learn.runs.OldRunWarning`."""
    obj = load_json_file(path, "report", missing_hint="run `tltlc evaluate RUN` first")
    for key in ("format", "version"):
        if isinstance(obj, dict) and key not in obj:
            raise ArtifactError(f"{path}: key {key} is missing: not a {REPORT_FORMAT} file",
                                hint="run `tltlc evaluate RUN` to write it again")
    if not isinstance(obj, dict) or obj.get("format") != REPORT_FORMAT:
        raise ArtifactError(f"{path}: not a {REPORT_FORMAT} file",
                            hint="run `tltlc evaluate RUN` to write it again")
    version = obj.get("version")
    if isinstance(version, bool) or version not in REPORT_VERSIONS:
        raise ArtifactError(f"{path}: {REPORT_FORMAT} version {clip(repr(version))}, written "
                            f"by {writer_of(obj.get('tltlc_version'))}; this tltlc reads "
                            f"versions 1-{REPORT_VERSION}",
                            hint="run `tltlc evaluate RUN` to write it again")
    if version < 2:
        warnings.warn(f"{path}: written before reports recorded their run (report version "
                      "1), so it cannot be checked against its run; `tltlc evaluate` writes "
                      "it again", OldRunWarning, stacklevel=1)
        return cast(Report, obj)   # (version 1: the keys it has)
    hint = "the file is damaged or was edited; run `tltlc evaluate RUN` to write it again"
    for key in REPORT_KEYS:
        if key not in obj and not (version < 3 and key in NEW_IN_3):
            raise ArtifactError(f"{path}: key {key} is missing", hint=hint)
    rows = obj["per_seed"]
    if not isinstance(rows, list):
        raise ArtifactError(f"{path}: per_seed is {clip(repr(rows))}, expected a list",
                            hint=hint)
    for j, row in enumerate(rows):
        if not isinstance(row, dict):
            raise ArtifactError(f"{path}: per_seed[{j}] is not a mapping", hint=hint)
        for key in PER_SEED_KEYS:
            if key not in row:
                raise ArtifactError(f"{path}: key per_seed[{j}].{key} is missing", hint=hint)
    if meta is not None and obj["run_id"] != meta.get("run_id"):
        raise ArtifactError(f"{path}: the report of another run (its run_id is not the one "
                            f"of {Path(path).parent / 'config.json'})",
                            hint="run `tltlc evaluate RUN` to evaluate this run")
    return cast(Report, obj)   # every key checked above


def report_is_current(report: Report, run: Path) -> str | None:
    """Why ``report`` (read by :func:`read_report`) is not the evaluation, as written, of
    the files now in ``run``; None where it is: of version 2, its content unedited (its
    ``content_sha256``), its run folder ``run``, its files' fingerprints those of the files
    there."""
    version = report.get("version")
    if version != REPORT_VERSION:
        return ("it predates reports that record their run" if version == 1 else
                f"it is of report version {version}, before optimal_reason")
    if report.get("content_sha256") != report_digest(report):
        return "its content does not match its content_sha256 (it was edited)"
    if report.get("run") != str(run):
        return "it names another run folder"
    files: Any = report.get("files")
    if not isinstance(files, dict) or files != report_files(run):
        return "it was computed from other policy.npz or curves.npz files than the run's"
    return None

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


def run_settings(meta: RunMeta) -> dict[str, str]:
    """The training settings of a run (its ``config.json``, read by
    :func:`~tltlc.learn.runs.read_run`) as comparable text: the spec and the world by file
    name and the first 12 hex digits of their SHA-256 (where they lie is no setting)."""
    cfg, sha = meta["config"], meta["sha256"]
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


def format_reports(reports: Sequence[Report], labels: Sequence[str] | None = None,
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
        ("optimal rate", [_rate_value(r.get("optimal_rate")) for r in reports]),
        ("  Wilson 95%", [_rate_interval(r.get("optimal_rate")) for r in reports]),
        ("greedy success", [_pct(r["greedy_success_rate"]["value"]) for r in reports]),
        ("stochastic success", [_pct(r["stochastic_success_rate"]) for r in reports]),
        ("greedy steps (success)", ["-" if r["greedy_mean_steps_success"] is None
                                    else f"{r['greedy_mean_steps_success']:.2f}"
                                    for r in reports]),
        ("optimal makespan", [str(r["optimal_makespan"]) for r in reports]),
        ("makespan lower bound", [str(r.get("makespan_lower_bound", "-")) for r in reports]),
        ("time-to-go", [str(r.get("time_to_go") or "-") for r in reports]),
        # (a makespan lower bound, where the optimum is not known, belongs in a row here)
        ("robustness mean", [f"{r['robustness']['mean']:.3f}" for r in reports]),
        ("robustness > 0", [_pct(r["robustness"]["positive"]) for r in reports]),
    ]
    if any("stochastic_world" in r for r in reports):
        rows += _stochastic_rows(reports)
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
    lines += [f"{label}: no optimal makespan: {r['optimal_reason']}"
              for label, r in zip(labels, reports, strict=True) if r.get("optimal_reason")]
    return "\n".join(lines)


def _stochastic_rows(reports: Sequence[Report]) -> list[tuple[str, list[str]]]:
    """The rows of a stochastic world's evaluation (docs/learning.md): the deployed
    policy's success probability under slips and failures, its interval, the centralized
    optimum, their ratio, the makespan of the successes."""
    sw = [r.get("stochastic_world") or {} for r in reports]

    def num(x: Any, fmt: str) -> str:
        return "-" if x is None else format(x, fmt)

    def spread(m: dict | None) -> str:
        if not m:
            return "-"
        q = m["quantiles"]
        return f"{m['mean']:.2f} ({q['10']:g}/{q['50']:g}/{q['90']:g})"

    return [
        ("slip success (greedy)", [_rate_value(w.get("greedy_success")) for w in sw]),
        ("  Wilson 95%", [_rate_interval(w.get("greedy_success")) for w in sw]),
        ("optimal probability", [num(w.get("optimal_probability"), ".6f") for w in sw]),
        ("  ratio to optimum", [num(w.get("ratio"), ".3f") for w in sw]),
        ("slip makespan (p10/50/90)", [spread(w.get("makespan")) for w in sw]),
        ("optimal makespan (exp.)", [num(w.get("optimal_expected_makespan"), ".2f")
                                     for w in sw]),
    ]


def _rate_value(rate: Rate | None) -> str:
    """A rate's value, or ``unknown`` (a report whose optimum is not known)."""
    return "unknown" if rate is None else _pct(rate["value"])


def _rate_interval(rate: Rate | None) -> str:
    return "-" if rate is None else "[" + ", ".join(_pct(x) for x in rate["wilson95"]) + "]"


def _ends(states: Sequence[dict] | None, jw: bool, top: int = TOP_STATES) -> list[str]:
    shown = [format_end_state(row, jw) for row in (states or [])[:top]]
    return shown + [""] * (top - len(shown))


def _best(best: dict | None) -> str:
    if not best:
        return "-"
    return f"{best['mean']:.2f} (min {best['min']:g}, start {best['start']:g})"


def _diagnostic_rows(reports: Sequence[Report]) -> list[tuple[str, list[str]]]:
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
