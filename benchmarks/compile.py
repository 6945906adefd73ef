"""Compile-time benchmark: tltlc (in process and as a CLI) against ltlf2dfa + MONA.

Run from the repository root::

    .venv/bin/python benchmarks/compile.py [--quick] [--timeout S] [--markdown OUT.md]
                                           [--baseline REV]

For every point (a formula family at a given size n, plus the paper spec) it measures

1. **tltlc in process**, two figures: *DFA ms*, ``compile_formula(parse_formula(text))``
   (parse, exploration, minimization, canonical numbering: the minimal DFA with its
   transition diagram, which is what MONA outputs too: a BDD, no DNF), and *+guards ms*,
   the same plus every edge's guard rendered (``Fspa.guard_texts()``: the canonical DNF of
   every edge as the ASCII text fspa.json holds). Each in a fresh child process
   (``multiprocessing``, spawn).  The first call in that process is reported as *cold*
   (it builds or loads the Lark parser); it doubles as the warm-up, and the ms columns
   are the best of ``--reps`` further calls.  *peak MB* is the child's peak resident set
   size (``ru_maxrss``, interpreter included).  The whole point is bounded by
   ``--tltlc-timeout`` seconds (default 60): past it the child is killed and the point is
   recorded as a timeout, so a blow-up never hangs the benchmark.  If the cold call
   finished but no warm one did, the ratios use the cold time and say ``(cold)``.
   With ``--baseline REV`` the same is measured for revision ``REV`` of this repository
   (a git worktree, in its own child), so that old and new are compared in one run.
2. **tltlc CLI**: ``tltlc compile - -o TMPDIR --json`` with ``spec <formula>`` on
   stdin, wall time of the whole subprocess (interpreter start included), best of
   ``--cli-reps`` runs.  Skipped where not even the cold in-process call finished.
3. **ltlf2dfa + MONA end to end**: ltlf2dfa parse + MONA program generation + running
   ``mona -q -u -w`` (what ``formula.to_dfa(mona_dfa_out=True)`` does; ltlf2dfa's
   optional sympy-based DOT conversion is not included), in a persistent child
   process whose ltlf2dfa parser is already built, best of ``--mona-reps`` runs.
   Each point is bounded by ``--timeout`` seconds (default 20).

Repetitions beyond the first stop early once a point has spent ``--rep-budget``
seconds, so slow points get fewer repetitions (the count is in the Markdown).

The state counts of tltlc (in process and CLI) and MONA are recorded and compared;
a disagreement prints a WARNING.  This script makes no timing assertions.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import importlib.metadata
import json
import multiprocessing as mp
import os
import platform
import shlex
import shutil
import subprocess  # nosec B404 - list argv, no shell
import sys
import tempfile
import time
from collections.abc import Callable
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

PAPER_SPEC = REPO / "specs" / "paper" / "spec.tltl"
_GRACE_S = 5.0  # extra wall time a child gets to report its own timeout


# ------------------------------------------------------------------------ families


def conjunction(n: int) -> str:
    return " & ".join(f"F p{i}" for i in range(1, n + 1))


def nested_sequence(n: int) -> str:
    text = f"F p{n}"
    for i in range(n - 1, 0, -1):
        text = f"F(p{i} & {text})"
    return text


def until_chain(n: int) -> str:
    text = f"p{n}"
    for i in range(n - 1, 0, -1):
        text = f"p{i} U ({text})" if i < n - 1 else f"p{i} U {text}"
    return text


def response(n: int) -> str:
    return " & ".join(f"G(p{i} -> F q{i})" for i in range(1, n + 1))


def go_then_do(n: int) -> str:
    return " & ".join(f"F(g{i} & X F d{i})" for i in range(1, n + 1))


#: (family, generator, sizes, sizes for --quick)
FAMILIES: list[tuple[str, Callable[[int], str], tuple[int, ...], tuple[int, ...]]] = [
    ("conjunction", conjunction, (2, 4, 6, 8, 10, 12, 14), (2, 4)),
    ("nested-seq", nested_sequence, (4, 8, 12, 16, 20, 30, 50), (4, 8)),
    ("until-chain", until_chain, (4, 8, 12, 16, 20, 30, 50), (4, 8)),
    ("response", response, (2, 4, 6, 8, 10), (2,)),
    ("go-then-do", go_then_do, (2, 4, 6, 8), (2,)),
]


@dataclasses.dataclass
class Point:
    family: str
    n: str
    source: str  # tltlc text: a formula, or a whole spec file when is_spec
    is_spec: bool
    ltlf2dfa: str = ""

    @property
    def spec_text(self) -> str:
        """What the CLI reads on stdin."""
        return self.source if self.is_spec else f"spec {self.source}\n"


def build_points(quick: bool) -> list[Point]:
    points = [
        Point(family, str(n), gen(n), False)
        for family, gen, sizes, quick_sizes in FAMILIES
        for n in (quick_sizes if quick else sizes)
    ]
    points.append(Point("paper-spec", "-", PAPER_SPEC.read_text(encoding="utf-8"), True))
    for p in points:
        p.ltlf2dfa = to_ltlf2dfa(_tltlc_formula(p.source, p.is_spec))
    return points


def _tltlc_formula(source: str, is_spec: bool) -> Any:
    from tltlc import parse_formula, parse_spec

    return parse_spec(source).formula if is_spec else parse_formula(source)


# ----------------------------------------------------- tltlc AST -> ltlf2dfa syntax


def to_ltlf2dfa(formula: Any) -> str:
    """Render a tltlc formula in ltlf2dfa syntax, fully parenthesised.

    ``a T b`` becomes ``F((a) & X(F(b)))`` (as in tests/oracles/formulas.py); a
    predicate call ``go(s1)`` becomes the atom ``go_s1``.  Comparisons have no
    ltlf2dfa counterpart and are rejected.
    """
    from tltlc.logic import syntax as S

    names: dict[str, Any] = {}

    def atom(term: Any) -> str:
        if isinstance(term, S.Name):
            name = term.id
        else:
            parts = [term.name]
            for arg in term.args:
                if not isinstance(arg, (S.Name, S.Num)):
                    raise ValueError(f"cannot name predicate argument {arg!r} for ltlf2dfa")
                parts.append(str(arg.id if isinstance(arg, S.Name) else arg.value))
            name = "_".join(parts)
        name = name.lower().replace(".", "_")
        if names.setdefault(name, term) != term:
            raise ValueError(f"two predicates map to the ltlf2dfa atom {name!r}")
        return name

    def go(f: Any) -> str:
        if isinstance(f, S.Const):
            return "true" if f.value else "false"
        if isinstance(f, S.Atom):
            return atom(f.term)
        if isinstance(f, S.Compare):
            raise ValueError("comparisons cannot be given to ltlf2dfa")
        if isinstance(f, S.Not):
            return f"!({go(f.operand)})"
        if isinstance(f, S.Next):
            return f"X({go(f.operand)})"
        if isinstance(f, S.Eventually):
            return f"F({go(f.operand)})"
        if isinstance(f, S.Always):
            return f"G({go(f.operand)})"
        left, right = go(f.left), go(f.right)
        if isinstance(f, S.Then):
            return f"F(({left}) & X(F({right})))"
        op = {S.And: "&", S.Or: "|", S.Implies: "->", S.Iff: "<->", S.Until: "U"}[type(f)]
        return f"({left} {op} {right})"

    return go(formula)


# ---------------------------------------------------------------- child processes


def _tltlc_child(
    conn: Connection, source: str, is_spec: bool, reps: int, rep_budget: float, mem_mb: int,
    tree: str | None = None,
) -> None:
    """Measure tltlc in this fresh process; report each result through ``conn``. With
    ``tree``, the tltlc of that source tree (a baseline worktree) is measured, and only its
    ``compile_formula`` (older trees render guards inside it)."""
    try:
        if mem_mb > 0:
            import resource

            limit = mem_mb * 1024 * 1024
            resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
        if tree is not None:
            sys.path.insert(0, tree)
            for name in [m for m in sys.modules if m == "tltlc" or m.startswith("tltlc.")]:
                del sys.modules[name]
        from tltlc import compile_formula, parse_formula, parse_spec

        def once(kind: str) -> float:
            """One compilation; sends its DFA time, then its time with guards rendered."""
            t0 = time.perf_counter()
            f = parse_spec(source).formula if is_spec else parse_formula(source)
            fspa = compile_formula(f)
            t1 = time.perf_counter()
            conn.send((kind, (t1 - t0) * 1e3, fspa.num_states))
            if tree is None:
                fspa.guard_texts()
            t2 = time.perf_counter()
            conn.send((kind + "-full", (t2 - t0) * 1e3))
            return (t2 - t0) * 1e3

        once("cold")  # cold: first call in the process, builds the parser
        spent = 0.0
        i = 0
        # at least `reps` calls (fewer past the budget); fast points repeat until 0.25 s
        # are spent (at most 200 calls), so that sub-millisecond figures are not noise
        while i < reps or (spent < 0.25 and i < 200):
            full = once("rep")
            spent += full / 1e3
            i += 1
            if i < reps and spent + full / 1e3 > rep_budget:
                break
        conn.send(("peak", _peak_mb()))
        conn.send(("done",))
    except BaseException as exc:  # noqa: BLE001 - report anything, MemoryError included
        try:
            conn.send(("peak", _peak_mb()))
        except Exception:  # noqa: BLE001, S110
            pass
        conn.send(("error", f"{type(exc).__name__}: {exc}"[:300]))
    finally:
        conn.close()


def _peak_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def _mona_child(conn: Connection) -> None:
    """Persistent MONA worker: receives (ltlf2dfa_text, reps, timeout_s, rep_budget)."""
    from tests.oracles.mona import MonaError, mona_program, parse_mona_output, run_mona

    run_mona(mona_program("F(a) & G(b)"), 30.0)  # build ltlf2dfa's parser, warm mona
    conn.send(("ready",))
    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        text, reps, timeout_s, rep_budget = task
        try:
            start = time.perf_counter()
            states = None
            for _ in range(reps):
                remaining = timeout_s - (time.perf_counter() - start)
                if remaining <= 0:
                    raise MonaError("timeout")
                t0 = time.perf_counter()
                program = mona_program(text)  # ltlf2dfa parse + MONA program
                out = run_mona(program, remaining)
                ms = (time.perf_counter() - t0) * 1e3
                if states is None:  # outside the timed region
                    states = parse_mona_output(out).num_states
                conn.send(("rep", ms, states))
                if time.perf_counter() - start + ms / 1e3 > min(rep_budget, timeout_s):
                    break
            conn.send(("done",))
        except MonaError as exc:
            kind = "timeout" if "timed out" in str(exc) or str(exc) == "timeout" else "error"
            conn.send((kind, str(exc)[:300]))
        except Exception as exc:  # noqa: BLE001
            conn.send(("error", f"{type(exc).__name__}: {exc}"[:300]))


@dataclasses.dataclass
class Measure:
    """Outcome of one timing at one point."""

    best_ms: float | None = None
    cold_ms: float | None = None
    full_ms: float | None = None     # tltlc: with every guard rendered
    cold_full_ms: float | None = None
    peak_mb: float | None = None
    reps: int = 0
    states: int | None = None
    status: str = "ok"  # ok | timeout | error | skipped | partial
    detail: str = ""


def _collect(conn: Connection, deadline: float, m: Measure) -> None:
    """Read a child's messages into ``m`` until it is done or ``deadline`` passes."""
    while True:
        remaining = deadline - time.perf_counter()
        if remaining <= 0 or not conn.poll(remaining):
            m.status = "timeout" if m.best_ms is None else "partial"
            return
        try:
            msg = conn.recv()
        except EOFError:
            m.status, m.detail = "error", "child exited without a result"
            return
        kind = msg[0]
        if kind == "cold":
            m.cold_ms, m.states = msg[1], msg[2]
        elif kind == "cold-full":
            m.cold_full_ms = msg[1]
        elif kind == "rep":
            m.best_ms = msg[1] if m.best_ms is None else min(m.best_ms, msg[1])
            m.reps += 1
            m.states = msg[2]
        elif kind == "rep-full":
            m.full_ms = msg[1] if m.full_ms is None else min(m.full_ms, msg[1])
        elif kind == "peak":
            m.peak_mb = msg[1]
        elif kind == "done":
            return
        else:  # timeout / error
            m.status, m.detail = kind, msg[1]
            return


def measure_tltlc(ctx: Any, p: Point, args: argparse.Namespace,
                  tree: str | None = None) -> Measure:
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(
        target=_tltlc_child,
        args=(child, p.source, p.is_spec, args.reps, args.rep_budget, args.memory_limit_mb,
              tree),
        daemon=True,
    )
    proc.start()
    child.close()
    m = Measure()
    _collect(parent, time.perf_counter() + args.tltlc_timeout, m)
    if proc.is_alive():
        proc.kill()
    proc.join()
    parent.close()
    if m.status == "timeout" and m.cold_ms is not None:
        m.detail = "warm repetition did not finish"
    return m


class MonaWorker:
    """A persistent MONA child process, restarted after a timeout."""

    def __init__(self, ctx: Any) -> None:
        self.ctx = ctx
        self.proc: Any = None
        self.conn: Connection | None = None

    def _start(self) -> Connection:
        parent, child = self.ctx.Pipe(duplex=True)
        self.proc = self.ctx.Process(target=_mona_child, args=(child,), daemon=True)
        self.proc.start()
        child.close()
        if not parent.poll(60) or parent.recv() != ("ready",):
            raise RuntimeError("the MONA worker did not start")
        self.conn = parent
        return parent

    def stop(self) -> None:
        if self.proc is not None:
            if self.conn is not None:
                try:
                    self.conn.send(None)
                except OSError:
                    pass
            self.proc.join(2)
            if self.proc.is_alive():
                self.proc.kill()
                self.proc.join()
        if self.conn is not None:
            self.conn.close()
        self.proc = self.conn = None

    def measure(self, p: Point, args: argparse.Namespace) -> Measure:
        conn = self.conn or self._start()
        conn.send((p.ltlf2dfa, args.mona_reps, args.timeout, args.rep_budget))
        m = Measure()
        _collect(conn, time.perf_counter() + args.timeout + _GRACE_S, m)
        if m.status in ("timeout", "partial"):  # the child is stuck: replace it
            self.proc.kill()
            self.proc.join()
            conn.close()
            self.proc = self.conn = None
        if m.status == "partial":
            m.status = "ok"
        return m


def tltlc_argv() -> list[str]:
    exe = Path(sys.executable).parent / "tltlc"
    if exe.exists():
        return [str(exe)]
    found = shutil.which("tltlc")
    return [found] if found else [sys.executable, "-m", "tltlc"]


def measure_cli(p: Point, args: argparse.Namespace, budget_s: float) -> Measure:
    m = Measure()
    spent = 0.0
    with tempfile.TemporaryDirectory(prefix="tltlc-bench-") as tmp:
        for i in range(args.cli_reps):
            argv = [*tltlc_argv(), "compile", "-", "-o", str(Path(tmp) / f"run{i}"), "--json"]
            t0 = time.perf_counter()
            try:
                proc = subprocess.run(  # nosec B603 - list argv, no shell
                    argv,
                    input=p.spec_text,
                    capture_output=True,
                    text=True,
                    timeout=budget_s,
                    check=False,
                )
            except subprocess.TimeoutExpired:
                if m.best_ms is None:
                    m.status = "timeout"
                return m
            ms = (time.perf_counter() - t0) * 1e3
            if proc.returncode != 0:
                m.status, m.detail = "error", (proc.stderr.strip() or proc.stdout.strip())[-300:]
                return m
            m.states = int(json.loads(proc.stdout)["states"])
            m.best_ms = ms if m.best_ms is None else min(m.best_ms, ms)
            m.reps += 1
            spent += ms / 1e3
            if spent + ms / 1e3 > args.rep_budget:
                break
    return m


# ------------------------------------------------------------------------- report


def machine_lines() -> list[str]:
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.lower().startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        usable = os.cpu_count() or 0
    versions = []
    for pkg in ("tltlc", "ltlf2dfa", "lark"):
        try:
            versions.append(f"{pkg} {importlib.metadata.version(pkg)}")
        except importlib.metadata.PackageNotFoundError:
            versions.append(f"{pkg} (not installed)")
    mona = shutil.which("mona") or "not found"
    return [
        f"machine:  {platform.platform()}",
        f"cpu:      {cpu} ({os.cpu_count()} logical cores, {usable} usable)",
        f"python:   {platform.python_implementation()} {platform.python_version()}"
        f" ({sys.executable})",
        f"packages: {', '.join(versions)}; mona: {mona}",
        f"command:  {shlex.join([sys.executable, *sys.argv])}",
    ]


def _ms(m: Measure, limit_s: float, cold: bool = False) -> str:
    value = m.cold_ms if cold else m.best_ms
    if value is not None:
        return f"{value:.1f}" if value < 1000 else f"{value:,.0f}"
    if m.status == "timeout":
        return f"timeout >{limit_s:g}s"
    return m.status


def _num(r: float) -> str:
    if r >= 100:
        return f"{r:,.0f}"
    return f"{r:.2f}" if r >= 0.01 else f"{r:.1g}"


def _ratio(a: Measure, a_limit: float, b: Measure, b_limit: float) -> str:
    """``a / b``; a bound (``<`` or ``>``) when exactly one side timed out.

    When no warm tltlc call finished but the cold one did, the cold time is used
    and the ratio is marked ``(cold)``.
    """
    if a.best_ms is None and a.cold_ms is not None:
        warm = dataclasses.replace(a, best_ms=a.cold_ms, status="ok")
        return _ratio(warm, a_limit, b, b_limit) + " (cold)"
    if a.best_ms is not None and b.best_ms is not None:
        return _num(a.best_ms / b.best_ms)
    if a.best_ms is not None and b.status == "timeout":
        return "<" + _num(a.best_ms / (b_limit * 1e3))
    if b.best_ms is not None and a.status == "timeout":
        return ">" + _num(a_limit * 1e3 / b.best_ms)
    return "-"


HEADERS = [
    "family", "n", "states", "MONA states", "tltlc cold ms", "DFA ms", "+guards ms",
    "peak MB", "tltlc CLI ms", "MONA ms", "DFA/MONA", "+guards/MONA", "CLI/MONA",
]
BASELINE_HEADERS = ["baseline ms", "DFA/baseline", "+guards/baseline"]


def _full(m: Measure) -> Measure:
    """The with-guards figures of a tltlc measure, as a measure of their own."""
    return dataclasses.replace(m, best_ms=m.full_ms, cold_ms=m.cold_full_ms)


def row(p: Point, t: Measure, c: Measure, mo: Measure, args: argparse.Namespace,
        base: Measure | None = None) -> list[str]:
    states = t.states if t.states is not None else c.states
    lim = args.tltlc_timeout
    out = [
        p.family,
        p.n,
        "?" if states is None else str(states),
        "?" if mo.states is None else str(mo.states),
        _ms(t, lim, cold=True),
        _ms(t, lim),
        _ms(_full(t), lim),
        "-" if t.peak_mb is None else f"{t.peak_mb:,.0f}",
        _ms(c, lim),
        _ms(mo, args.timeout),
        _ratio(t, lim, mo, args.timeout),
        _ratio(_full(t), lim, mo, args.timeout),
        _ratio(c, lim, mo, args.timeout),
    ]
    if base is not None:
        out += [_ms(base, lim), _ratio(t, lim, base, lim), _ratio(_full(t), lim, base, lim)]
    return out


def headers(baseline: bool) -> list[str]:
    return HEADERS + (BASELINE_HEADERS if baseline else [])


def text_table(rows: list[list[str]], baseline: bool = False) -> str:
    HEADERS = headers(baseline)  # noqa: N806
    widths = [max(len(r[i]) for r in [HEADERS, *rows]) for i in range(len(HEADERS))]
    left = {0}

    def fmt(r: list[str]) -> str:
        cells = enumerate(zip(r, widths, strict=True))
        return "  ".join(c.ljust(w) if i in left else c.rjust(w) for i, (c, w) in cells)

    return "\n".join([fmt(HEADERS), "  ".join("-" * w for w in widths), *map(fmt, rows)])


def markdown(
    header: list[str], rows: list[list[str]], notes: list[str], args: argparse.Namespace
) -> str:
    HEADERS = headers(bool(args.baseline))  # noqa: N806
    out = ["# tltlc compile benchmark", "", "```", *header, "```", ""]
    out += [
        f"Settings: tltlc in process = best of up to {args.reps} warm calls after one cold "
        f"call (the first call in a fresh child process: it builds or loads the Lark "
        f"parser), {args.tltlc_timeout:g} s per point; DFA ms = parse + compile_formula "
        f"(the minimal DFA as its transition diagram), +guards ms = that plus every edge's "
        f"guard text (Fspa.guard_texts()); peak MB = the child's peak RSS; tltlc CLI = "
        f"best of up to {args.cli_reps} subprocess runs (wall time); MONA = ltlf2dfa parse "
        f"+ MONA program + `mona -q -u -w`, best of up to {args.mona_reps}, "
        f"{args.timeout:g} s per point; repetitions stop early after {args.rep_budget:g} s.",
        "",
        "| " + " | ".join(HEADERS) + " |",
        "|" + "|".join("---" if i < 2 else "---:" for i in range(len(HEADERS))) + "|",
    ]
    out += ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows]
    if notes:
        out += ["", "Notes:", "", *[f"- {n}" for n in notes]]
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a small subset (smoke test)")
    ap.add_argument("--timeout", type=float, default=20.0,
                    help="seconds per point for ltlf2dfa + MONA (default 20)")
    ap.add_argument("--tltlc-timeout", type=float, default=60.0,
                    help="seconds per point for tltlc in process, and per CLI run (default 60)")
    ap.add_argument("--reps", type=int, default=None,
                    help="warm in-process repetitions (default 5, 3 with --quick)")
    ap.add_argument("--cli-reps", type=int, default=None,
                    help="CLI runs per point (default 3, 1 with --quick)")
    ap.add_argument("--mona-reps", type=int, default=3, help="MONA runs per point (default 3)")
    ap.add_argument("--rep-budget", type=float, default=5.0,
                    help="stop repeating a measurement after this many seconds (default 5)")
    ap.add_argument("--memory-limit-mb", type=int, default=8192,
                    help="address-space limit of the tltlc child, 0 for none (default 8192)")
    ap.add_argument("--markdown", metavar="OUT.md", help="also write the table as Markdown")
    ap.add_argument("--baseline", metavar="REV", default=None,
                    help="also measure compile_formula of git revision REV (a worktree)")
    ap.add_argument("--only", metavar="FAMILY", action="append", default=None,
                    help="measure only these families (repeatable; paper-spec is one)")
    args = ap.parse_args(argv)
    if args.reps is None:
        args.reps = 3 if args.quick else 5
    if args.cli_reps is None:
        args.cli_reps = 1 if args.quick else 3
    for name in ("reps", "cli_reps", "mona_reps"):
        if getattr(args, name) < 1:
            ap.error(f"--{name.replace('_', '-')} must be at least 1")

    started = time.perf_counter()
    header = machine_lines()
    print("\n".join(header), flush=True)
    print(flush=True)

    if shutil.which("mona") is None:
        print("error: the `mona` executable is not on PATH", file=sys.stderr)
        return 2
    ctx = mp.get_context("spawn")
    points = build_points(args.quick)
    if args.only:
        points = [p for p in points if p.family in args.only]
    worker = MonaWorker(ctx)
    rows: list[list[str]] = []
    notes: list[str] = []
    stack = contextlib.ExitStack()
    base_tree: str | None = None
    if args.baseline:
        sys.path.insert(0, str(REPO / "benchmarks"))
        from machine import baseline_worktree

        scratch = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="tltlc-cb-")))
        base_tree = str(stack.enter_context(baseline_worktree(REPO, args.baseline, scratch)))
        header.append(f"baseline: git revision {args.baseline} (compile_formula in process)")
    try:
        for p in points:
            t = measure_tltlc(ctx, p, args)
            base = measure_tltlc(ctx, p, args, base_tree) if base_tree else None
            if t.best_ms is not None or t.cold_ms is not None:
                c = measure_cli(p, args, args.tltlc_timeout)
            else:
                c = Measure(status="skipped")
            mo = worker.measure(p, args)
            r = row(p, t, c, mo, args, base)
            rows.append(r)
            print(f"[{len(rows)}/{len(points)}] " + "  ".join(
                f"{h}={v}" for h, v in zip(headers(base is not None), r, strict=True)),
                file=sys.stderr, flush=True)
            label = f"{p.family} n={p.n}"
            for what, m in (("tltlc", t), ("tltlc CLI", c), ("MONA", mo)):
                if m.status == "error":
                    notes.append(f"{label}: {what} failed: {m.detail}")
                if m.status == "timeout":
                    if m.cold_ms is not None:
                        notes.append(
                            f"{label}: {what} cold call took {m.cold_ms / 1e3:.1f} s; a warm "
                            f"call did not finish within the {args.tltlc_timeout:g} s budget"
                        )
                    else:
                        limit = args.timeout if what == "MONA" else args.tltlc_timeout
                        notes.append(f"{label}: {what} timed out (> {limit:g} s)")
            counts = {k: m.states for k, m in (("tltlc", t), ("CLI", c), ("MONA", mo))
                      if m.states is not None}
            if len(set(counts.values())) > 1:
                msg = f"state counts disagree at {label}: " + ", ".join(
                    f"{k} {v}" for k, v in counts.items())
                notes.append("WARNING: " + msg)
                print("WARNING: " + msg, file=sys.stderr, flush=True)
            if t.best_ms is not None and t.best_ms > 1000:
                notes.append(f"{label}: tltlc slow, {t.best_ms / 1e3:.1f} s in process")
    finally:
        worker.stop()
        stack.close()

    print(text_table(rows, bool(args.baseline)))
    if notes:
        print("\nNotes:")
        for n in notes:
            print(f"  - {n}")
    elapsed = time.perf_counter() - started
    print(f"\nbenchmark runtime: {elapsed:.1f} s")
    if args.markdown:
        md = markdown(header, rows, [*notes, f"benchmark runtime: {elapsed:.1f} s"], args)
        Path(args.markdown).write_text(md, encoding="utf-8")
        print(f"wrote {args.markdown}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
