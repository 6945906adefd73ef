"""The ``tltlc`` command line: thin Typer commands over library functions.

This is the only module that turns :class:`~tltlc.errors.TltlcError` into messages and
exit codes (2 for bad input), and it never shows a traceback for them. Anything else that
escapes a command is a bug: :class:`_Guarded` turns it into one line, a crash report and
exit code 70 (:mod:`tltlc.crash`; ``--debug`` or ``TLTLC_DEBUG=1`` shows the traceback).

Each command imports its stage inside its function: a call loads only what its command
needs (`tltlc compile SPEC` never loads numpy, matplotlib or the learners; numpy alone is
about 60 ms of a ~270 ms call, `python -X importtime`).
"""

from __future__ import annotations

import contextlib
import inspect
import json
import sys
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Annotated, Any, Optional

import typer
from typer.core import TyperGroup

from . import __version__
from .errors import TltlcError
from .limits import MAX_SWEEP_RUNS
from .train_options import ALGOS

EXIT_CODES = ("Exit codes: 0 success; 1 findings (check) or a task that is not realizable "
              "(plan); 2 bad input (one message with the file and the field, and a hint); "
              "70 internal error (a bug: one line naming a crash report; --debug or "
              "TLTLC_DEBUG=1 shows the traceback); 130 interrupted (Ctrl-C; train writes a "
              "checkpoint first); 141 the reader of stdout went away (| head), quietly. A "
              "stdout or stderr that cannot be written (full, closed) is exit 2. With "
              "--json, a failure also prints one JSON object on stdout: {\"error\": "
              "{file, line, column, message, hint, exit_code}}.")

_debug = [False]   # --debug of the current call (set by the main callback)
_json = [False]    # --json of the current call: errors as one JSON object on stdout too


class _Guarded(TyperGroup):
    """The top-level group: an exception that no command turned into a message is
    reported by the last resort (:func:`tltlc.crash.report_crash`, exit code 70), never as a
    raw traceback; a stray :class:`TltlcError` gets its own message and code."""

    def main(self, args: Sequence[str] | None = None, *rest: Any, **kw: Any) -> Any:
        from .streams import guarded

        argv = list(sys.argv[1:] if args is None else args)
        _debug[0] = False
        _json[0] = _json_asked(self, argv)
        if not kw.get("standalone_mode", True):   # a caller that wants the return value
            return self._run(argv, *rest, **kw)
        with guarded() as guard:   # stdout/stderr closed, full or cut: exit 2 or 141
            try:
                self._run(argv, *rest, **kw)
                code: object = 0
            except SystemExit as exc:
                code = exc.code
        raise SystemExit(guard.exit_code(code if isinstance(code, int) else
                                         0 if code is None else 1))

    def _run(self, argv: list[str], *rest: Any, **kw: Any) -> Any:
        from .streams import EXIT_PIPE, BrokenPipe

        try:
            with _one_line_warnings():
                return super().main(argv, *rest, **kw)
        except TltlcError as err:   # a command that did not catch its own error
            raise SystemExit(_fail(err).exit_code) from None
        except BrokenPipe:   # the reader of stdout went away (| head): quietly
            raise SystemExit(EXIT_PIPE) from None
        except Exception as exc:
            raise SystemExit(_crash(exc, argv)) from None

    def make_context(self, *args: Any, **kw: Any) -> Any:
        try:
            return super().make_context(*args, **kw)
        except typer.TyperException as exc:   # a usage error of the top-level options
            _usage_json(exc)
            raise

    def invoke(self, ctx: Any) -> Any:
        try:
            return super().invoke(ctx)
        except typer.TyperException as exc:   # a usage error: unknown command, bad value
            _usage_json(exc)
            raise


def _json_asked(group: TyperGroup, argv: list[str]) -> bool:
    """Whether ``tltlc ARGV`` asks for JSON on stdout (``--json``; ``check --format json``),
    read from the words before the command line is parsed, so that a usage error (a bad
    option value) is a JSON object too. The command sets it again from its parsed options."""
    words = argv[: argv.index("--")] if "--" in argv else argv
    names = [w for w in words if not w.startswith("-")]
    command = group.commands.get(names[0]) if names else None
    if command is None or not any("--json" in getattr(p, "opts", ()) for p in command.params):
        return False
    if "--json" in words:
        return True
    return names[0] == "check" and ("--format=json" in words or any(
        a == "--format" and b == "json" for a, b in zip(words, words[1:], strict=False)))


def _json_error(message: str, *, exit_code: int, hint: str | None = None,
                file: str | None = None, line: int | None = None,
                column: int | None = None) -> None:
    """Under ``--json``, a failure as one JSON object on stdout (docs/cli.md, "Scripts"):
    ``{"error": {"file", "line", "column", "message", "hint", "exit_code"}}``, null where
    unknown. A stdout that cannot be written keeps its own exit code (2 or 141)."""
    from .streams import BrokenPipe, StreamError

    if not _json[0]:
        return
    _json[0] = False   # one object per call
    error = {"file": file, "line": line, "column": column, "message": message,
             "hint": hint, "exit_code": exit_code}
    try:
        sys.stdout.write(json.dumps({"error": error}, indent=2, ensure_ascii=False) + "\n")
        sys.stdout.flush()
    except (BrokenPipe, StreamError):
        pass


def _usage_json(exc: typer.TyperException) -> None:
    """A usage error that Click reports (unknown option, bad value, missing argument) as a
    JSON object under ``--json``; Click still prints its own message on stderr."""
    ctx = getattr(exc, "ctx", None)
    path = getattr(ctx, "command_path", None)
    _json_error(exc.format_message(), exit_code=int(getattr(exc, "exit_code", 2)),
                hint=f"see `{path} --help`" if path else None)


def _stdin() -> str:
    from .artifacts import read_stdin

    return read_stdin()


def _crash(exc: BaseException, argv: list[str]) -> int:
    from .crash import one_line, report_crash

    code = report_crash(exc, argv, debug=_debug[0])
    _json_error(f"internal error ({one_line(exc)})", exit_code=code,
                hint="a bug in tltlc: the line on standard error names the crash report; "
                "please report it with that file")
    return code


# the values that complete in a shell (tltlc --install-completion): written out here, as
# reading them from the library would load numpy on every call (tests/test_cli_json.py
# checks them against the library's own lists); what is accepted is the library's to say
COMPILE_FORMATS = ("json", "dot", "hoa")
CHECK_FORMATS = ("text", "json", "github")
REWARD_TERMS = ("original", "robustness", "rho", "J", "Jw", "phi", "togo")
OBSERVATION_PARTS = ("services", "clock")
EXECUTORS = ("local", "ray")
STYLES = ("auto", "full", "summary")
DECOMPOSE = ("auto", "never", "always")
_DECOMPOSE_HELP = ("auto, never or always: keep a conjunction's conjuncts (grouped by shared "
                   "atoms) as separate automata stepped together instead of multiplying them "
                   "out; auto does where their product has more than 1024 states "
                   "(docs/semantics.md, Decomposed automata).")


def _choices(values: Sequence[str]) -> Any:
    """A completion callback offering ``values`` that start with what is typed."""
    def complete(incomplete: str) -> list[str]:
        return [v for v in values if v.startswith(incomplete)]
    return complete


def _terms(incomplete: str, first: Sequence[str], rest: Sequence[str]) -> list[str]:
    """Completions of a ``+``-joined list: ``first`` for its first word, then ``rest``
    less the words already written."""
    head, _, word = incomplete.rpartition("+")
    used = head.split("+") if head else []
    pool = rest if head else first
    return [f"{head}+{t}" if head else t for t in pool
            if t.startswith(word) and t not in used]


def _complete_reward(incomplete: str) -> list[str]:
    return _terms(incomplete, REWARD_TERMS, REWARD_TERMS)


def _complete_observation(incomplete: str) -> list[str]:
    got = _terms(incomplete, ("vertex",), OBSERVATION_PARTS)
    return (["auto"] + got) if "auto".startswith(incomplete) else got


app = typer.Typer(
    name="tltlc",
    cls=_Guarded,
    help="Compile TLTL task specifications into finite state predicate automata.",
    epilog=EXIT_CODES,
    context_settings={"help_option_names": ["-h", "--help"]},
    no_args_is_help=True,
    add_completion=True,   # --install-completion, --show-completion (no start-up cost)
    pretty_exceptions_enable=False,
)


def _fail(err: TltlcError) -> typer.Exit:
    from .streams import BrokenPipe, StreamError

    try:
        sys.stderr.write(err.render() + "\n")
        if isinstance(err, StreamError):
            err.said = True
    except (BrokenPipe, StreamError):   # stderr itself failed: the exit code still says it
        pass
    if not isinstance(err, StreamError):   # a failing stream: stdout may hold the result
        loc = err.location
        _json_error(err.message, exit_code=err.exit_code, hint=err.hint,
                    file=loc.path if loc else None, line=loc.line if loc else None,
                    column=loc.column if loc else None)
    return typer.Exit(err.exit_code)


def _output(value: str | None) -> str | None:
    """The callback of every -o/--out: an empty, NUL-holding or over-long path is a one-line
    error before any work (:func:`tltlc.filenames.check_output_arg`)."""
    from .filenames import check_output_arg

    return value if value is None or value == "-" else check_output_arg(value)


def _warn(message: str) -> None:
    sys.stderr.write(message + "\n")


@contextlib.contextmanager
def _one_line_warnings() -> Iterator[None]:
    """tltlc's own warnings (a run file of an older run format: ``OldRunWarning``) as one
    line each on stderr (:func:`_warn`), each message once; other warnings as Python shows
    them."""
    seen: set[str] = set()
    shown = warnings.showwarning

    def show(message: Any, category: type[Warning], filename: str, lineno: int,
             file: Any = None, line: str | None = None) -> None:
        if not category.__module__.startswith("tltlc."):
            shown(message, category, filename, lineno, file, line)
        elif str(message) not in seen:
            seen.add(str(message))
            _warn(str(message))

    with warnings.catch_warnings():
        warnings.filterwarnings("always", module=r"tltlc\.")
        warnings.showwarning = show
        yield


_SEARCH_MEMORY = ("Refuse a search whose estimated memory exceeds this, e.g. 4G (before it "
                  "allocates, and as it grows; docs/learning.md, Resource preflight). "
                  "(default: the machine's memory; the cgroup's limit and ulimit -v always "
                  "apply; short MemAvailable only warns)")


def _version(value: bool) -> None:
    if value:
        typer.echo(f"tltlc {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[
        Optional[bool],
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version."),
    ] = None,
    debug: Annotated[
        bool,
        typer.Option("--debug", help="On an internal error, also print the traceback "
                     "(same as TLTLC_DEBUG=1)."),
    ] = False,
) -> None:
    """tltlc: TLTL specs -> FSPA -> multi-agent policies."""
    _debug[0] = debug


@app.command("compile")
def compile_cmd(
    spec: Annotated[
        Optional[str],
        typer.Argument(help="The spec file (.tltl), or - for stdin (or -f FORMULA)."),
    ] = None,
    formula: Annotated[
        Optional[str],
        typer.Option("-f", "--formula", help="Compile this formula instead of a spec file, "
                     "e.g. -f 'F a & G b' (no `spec` keyword needed; text with definitions "
                     "and a `spec` line is read as a spec)."),
    ] = None,
    out: Annotated[
        Optional[str],
        typer.Option("-o", "--out", callback=_output,
                     help="Output folder (default build/<spec stem>/, "
                     "build/formula/ for -f); with --format, the file (default and -: "
                     "stdout)."),
    ] = None,
    fmt: Annotated[
        Optional[str],
        typer.Option("--format", help="Make only one artifact, on stdout or in -o FILE: "
                     "json (fspa.json), dot (fspa.dot) or hoa (the automaton in HOA v1, "
                     "docs/formats.md).", autocompletion=_choices(COMPILE_FORMATS)),
    ] = None,
    json_out: Annotated[
        bool, typer.Option("--json", help="Print a JSON summary on stdout.")
    ] = False,
    max_states: Annotated[
        int,
        typer.Option(
            "--max-states",
            min=1,
            help="Stop with an error when the construction explores more than N states "
            "(counted before minimization).",
        ),
    ] = 100_000,
    weights: Annotated[
        Optional[str], typer.Option("--weights", help="YAML file of FSPA edge weights for J.")
    ] = None,
    world: Annotated[
        Optional[str],
        typer.Option(
            "--world",
            help="Check every atom against this world and write "
            "energy.world.json (J over the edges the world can take).",
        ),
    ] = None,
    max_memory: Annotated[
        Optional[str], typer.Option("--max-memory", help=_SEARCH_MEMORY)
    ] = None,
    decompose: Annotated[
        str, typer.Option("--decompose", help=_DECOMPOSE_HELP,
                          autocompletion=_choices(DECOMPOSE))
    ] = "auto",
) -> None:
    """Compile SPEC into fspa.json, energy.json and fspa.dot (or one artifact: --format).

    tltlc compile -f 'F a & G b' --format hoa prints the automaton in HOA v1."""
    from .artifacts import read_source
    from .compile import compile_artifact, compile_text
    from .resources import memory_budget

    _json[0] = json_out
    to_stdout = fmt is not None and out in (None, "-")
    try:
        _compile_args(spec, formula, out, fmt, json_out and to_stdout)
        if formula is not None:
            text, display = formula, "<formula>"
        else:
            assert spec is not None
            text, display = read_source(spec, _stdin() if spec == "-" else None)
        kw: dict[str, Any] = {"max_states": max_states, "weights_path": weights,
                              "world_path": world, "formula": formula is not None,
                              "decompose": decompose}
        with memory_budget(max_memory, automaton=True):
            if fmt is not None:
                result, data = compile_artifact(text, display, fmt,
                                                None if to_stdout else Path(str(out)), **kw)
            else:
                result = compile_text(text, display, Path(out) if out else None, **kw)
    except TltlcError as err:
        raise _fail(err) from None
    for line in result.warnings:   # an unsatisfiable spec, unreachable cells
        _warn(line)
    if to_stdout:   # the artifact alone: no summary
        sys.stdout.write(data.decode("utf-8"))
        return
    summary = result.summary()
    if json_out:
        sys.stdout.write(json.dumps(summary, indent=2, ensure_ascii=False) + "\n")
    note = result.free_atoms_note()
    if note is not None:
        _warn(note)
    _print_summary(summary)


def _compile_args(spec: str | None, formula: str | None, out: str | None, fmt: str | None,
                  json_clash: bool) -> None:
    """Refuse the combinations of `compile`'s arguments that mean nothing."""
    if spec is None and formula is None:
        raise TltlcError("no spec to compile",
                         hint="give a spec file, - for stdin, or -f FORMULA")
    if spec is not None and formula is not None:
        raise TltlcError("both a spec file and -f FORMULA were given",
                         hint="compile one of them")
    if out == "-" and fmt is None:
        raise TltlcError("-o - prints one artifact on stdout, and compile makes three",
                         hint="choose it with --format json (fspa.json), dot or hoa, "
                         "or give an output folder")
    if json_clash:
        raise TltlcError("--json and --format would both print on stdout",
                         hint="write the artifact with -o FILE, or leave out --json")


def _print_summary(summary: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console(stderr=True, highlight=False)
    table = Table(title=f"tltlc compile {summary['spec']}", show_header=False, box=None)
    comps = summary.get("components")
    if comps is not None:   # decomposed: the components, never multiplied out
        table.add_row("automaton", summary["automaton"])
        for k, c in enumerate(comps):
            table.add_row(f"component {k}", f"{' & '.join(c['parts'])}: {c['states']} states, "
                          f"{c['edges']} edges, final "
                          f"{', '.join(map(str, c['final'])) or 'none'}, trap "
                          f"{'none' if c['trap'] is None else c['trap']}")
        table.add_row("J", "max over the components' J")
    else:
        table.add_row("automaton", f"{summary['automaton']} (--decompose "
                      f"{summary['decompose']})")
        table.add_row("states", str(summary["states"]))
        table.add_row("edges", str(summary["edges"]))
        table.add_row("final", ", ".join(map(str, summary["final"])) or "none")
        table.add_row("absorbing", ", ".join(map(str, summary["absorbing"])) or "none")
        table.add_row("trap", "none" if summary["trap"] is None else str(summary["trap"]))
    table.add_row("time", f"{summary['seconds'] * 1000:.1f} ms")
    table.add_row("wrote", ", ".join(summary["files"].values()))
    console.print(table)


@app.command("plan")
def plan_cmd(
    spec: Annotated[str, typer.Argument(help="The spec file (.tltl), or - for stdin.")],
    world: Annotated[str, typer.Option("--world", help="The world file (YAML).")],
    json_out: Annotated[bool, typer.Option("--json", help="Print the plan as JSON.")] = False,
    max_states: Annotated[
        int, typer.Option("--max-states", min=1, help="Bound on the search's product states.")
    ] = 2_000_000,
    max_memory: Annotated[
        Optional[str], typer.Option("--max-memory", help=_SEARCH_MEMORY)
    ] = None,
    decompose: Annotated[
        str, typer.Option("--decompose", help="auto, never or always, as for compile: plan "
                          "searches one automaton, so a decomposed one is refused; never "
                          "multiplies the conjuncts out.", autocompletion=_choices(DECOMPOSE))
    ] = "auto",
    out: Annotated[
        Optional[str],
        typer.Option("--out", callback=_output,
                     help="Also write the plan as a run folder whose policy replays it by "
                     "the clock (evaluate and render it like a trained run); on a stochastic "
                     "world, the open-loop replay of the deterministic plan."),
    ] = None,
) -> None:
    """The minimum-makespan team plan (breadth-first search over positions x FSPA state).

    On a stochastic world (a dynamics section: slips, failed services) the maximum
    probability of success within the horizon over centralized joint policies, and the
    expected makespan of such a policy given success (value iteration, docs/check.md)."""
    from .analysis.core import unrealizable_core
    from .analysis.plan import format_plan
    from .automata.decomposed import refuse_product
    from .product.plan import plan
    from .resources import memory_budget
    from .task import load_task

    _json[0] = json_out
    try:
        _decompose_mode(decompose)
        with memory_budget(max_memory):
            task = load_task(spec, world, stdin_text=_stdin() if spec == "-" else None,
                             decompose=decompose)
            fspa = refuse_product(task.fspa, "plan searches the monolithic automaton",
                                  task.spec_path)
            if task.need_world().stochastic:   # slips and failures: a probability
                from .product.stochastic import format_optimum, optimum

                best = optimum(task.need_world(), fspa, max_states=max_states,
                               predicates=task.predicates)
                if out is not None:   # the open-loop replay of the deterministic plan
                    _write_plan_run(task, plan(task.need_world(), fspa,
                                               max_states=max_states,
                                               predicates=task.predicates), out)
                sys.stdout.write(json.dumps(best.to_json(), indent=2, ensure_ascii=False)
                                 + "\n" if json_out else format_optimum(best) + "\n")
                if best.probability == 0.0:
                    raise typer.Exit(1)
                return
            result = plan(task.need_world(), fspa, max_states=max_states,
                          predicates=task.predicates)
            if out is not None and result.realizable:
                _write_plan_run(task, result, out)
            # why not: the smallest set of conjuncts already unrealizable (docs/check.md)
            core = (None if result.realizable else
                    unrealizable_core(task, whole=result, max_states=max_states))
    except TltlcError as err:
        raise _fail(err) from None
    if json_out:
        obj = result.to_json()
        if not result.realizable:
            obj["core"] = core.to_json() if core is not None else None
        sys.stdout.write(json.dumps(obj, indent=2, ensure_ascii=False) + "\n")
    else:
        sys.stdout.write(format_plan(result, core) + "\n")
    if not result.realizable:
        raise typer.Exit(1)


def _write_plan_run(task: Any, result: Any, out: str) -> None:
    from .learn.replay import write_plan_run

    if task.spec_path in (None, "<stdin>"):
        raise TltlcError("--out needs the spec as a file (the run records its path)",
                         hint="save the spec to a file and pass its path")
    write_plan_run(task.spec_path, str(task.world_path), out, result)
    _warn(f"wrote the plan's run to {out} (tltlc evaluate {out})")


@app.command("prism")
def prism_cmd(
    spec: Annotated[str, typer.Argument(help="The spec file (.tltl), or - for stdin.")],
    world: Annotated[str, typer.Option("--world", help="The world file (YAML).")],
    out: Annotated[
        Optional[str],
        typer.Option("-o", "--out", callback=_output,
                     help="Output folder (default build/<spec stem>/): game.prism and "
                     "game.props."),
    ] = None,
    horizon: Annotated[
        Optional[int], typer.Option("--horizon", min=1, help="The steps of the property "
                                    "(default: the world's horizon).")
    ] = None,
    decompose: Annotated[
        str, typer.Option("--decompose", help="auto, never or always, as for compile: the "
                          "export writes one automaton, so a decomposed one is refused.",
                          autocompletion=_choices(DECOMPOSE))
    ] = "auto",
) -> None:
    """Write the FSPA-augmented game as a PRISM MDP (the team as one decision maker) and
    its property Pmax=? [F<=2H+1 "accept"] (docs/formats.md, "The PRISM export"), for Storm
    or PRISM: storm --prism game.prism --prop game.props."""
    from .artifacts import write_atomic
    from .automata.decomposed import refuse_product
    from .compile import default_out_dir
    from .product.prism import export_prism
    from .task import load_task

    try:
        _decompose_mode(decompose)
        task = load_task(spec, world, stdin_text=_stdin() if spec == "-" else None,
                         decompose=decompose)
        fspa = refuse_product(task.fspa, "the PRISM export writes the monolithic automaton",
                              task.spec_path)
        model, props = export_prism(task.need_world(), fspa, predicates=task.predicates,
                                    horizon=horizon)
        folder = Path(out) if out else default_out_dir("<stdin>" if spec == "-" else spec)
        folder.mkdir(parents=True, exist_ok=True)
        write_atomic(folder / "game.prism", model.encode("utf-8"))
        write_atomic(folder / "game.props", props.encode("utf-8"))
    except OSError as exc:   # (the folder: -o, or the default one)
        raise _fail(TltlcError(f"{exc.filename or out}: cannot write there ({exc.strerror})",
                               hint="choose a folder you can write")) from None
    except TltlcError as err:
        raise _fail(err) from None
    _warn(f"wrote {folder / 'game.prism'}, {folder / 'game.props'}")


@app.command("check")
def check_cmd(
    spec: Annotated[str, typer.Argument(help="The spec file (.tltl), or - for stdin.")],
    world: Annotated[str, typer.Option("--world", help="The world file (YAML).")],
    json_out: Annotated[bool, typer.Option("--json", help="Same as --format json.")] = False,
    fmt: Annotated[
        str, typer.Option("--format", help="text, json or github (workflow annotations).",
                          autocompletion=_choices(CHECK_FORMATS))
    ] = "text",
    strict: Annotated[bool, typer.Option("--strict", help="Warnings fail too (exit 1).")] = False,
    max_states: Annotated[
        int, typer.Option("--max-states", min=1, help="Bound on each world search.")
    ] = 2_000_000,
    max_memory: Annotated[
        Optional[str], typer.Option("--max-memory", help=_SEARCH_MEMORY)
    ] = None,
    decompose: Annotated[
        str, typer.Option("--decompose", help="auto, never or always, as for compile: check "
                          "searches one automaton, so a decomposed one is refused; never "
                          "multiplies the conjuncts out.", autocompletion=_choices(DECOMPOSE))
    ] = "auto",
) -> None:
    """Check a spec against a world for CI: exit 0 clean, 1 on findings, 2 on bad input."""
    from .analysis.check import check_files
    from .analysis.report import exit_code, format_github, format_json, format_text
    from .resources import memory_budget

    if json_out:
        fmt = "json"
    _json[0] = fmt == "json"
    if fmt not in CHECK_FORMATS:
        raise _fail(TltlcError(f"unknown --format {fmt!r}", hint="use text, json or github"))
    try:
        text = _stdin() if spec == "-" else None
        _decompose_mode(decompose)
        with memory_budget(max_memory):   # (a decomposed automaton: refused in one line)
            report = check_files(spec, world, max_states=max_states, stdin_text=text,
                                 decompose=decompose)
    except TltlcError as err:
        raise _fail(err) from None
    findings = report.findings
    if fmt == "json":
        out = format_json(findings, spec_path=report.spec.path, world_path=world)
    elif fmt == "github":
        out = format_github(findings)
    else:
        out = format_text(findings, report.spec.source)
    if out:
        sys.stdout.write(out if out.endswith("\n") else out + "\n")
    raise typer.Exit(exit_code(findings, strict))


def _decompose_mode(mode: str) -> None:
    if mode not in DECOMPOSE:
        raise TltlcError(f"unknown --decompose {mode!r}", hint="use auto, never or always")


_RUN_PATH = "the path in RUN/config.json"


def _shown(text: str, default: str) -> str:
    """A help text with its default, for options whose default is not their value (None:
    "not given", filled later from --config, the run folder or the defaults)."""
    return f"{text} (default: {default})"


@app.command("train")
def train_cmd(
    spec: Annotated[Optional[str], typer.Option("--spec", help=_shown(
        "The spec file (.tltl; not stdin: the run records its path and hash). With "
        "--resume: the run's spec moved elsewhere, checked by hash.", "from --config"))
    ] = None,
    world: Annotated[Optional[str], typer.Option("--world", help=_shown(
        "The world file (YAML). With --resume: the run's world moved elsewhere, checked "
        "by hash.", "from --config"))] = None,
    out: Annotated[Optional[str], typer.Option("--out", "-o", callback=_output, help=_shown(
        "The run folder.", "runs/<world>-<algo>-<reward>"))] = None,
    config: Annotated[
        Optional[str], typer.Option("--config", help="train.yaml; flags override it.")
    ] = None,
    preset: Annotated[Optional[str], typer.Option("--preset", help=_shown(
        "A named set of settings under --config's and the flags' own: paper (the paper's "
        "GAPS, Sec. 5; docs/learning.md, Presets).", "none"))] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue from the checkpoint "
                                                  "(a finished run: nothing changes; with "
                                                  "more --episodes, it trains on).")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar (no heartbeat "
                                        "lines when stderr is not a terminal).")] = False,
    workers: Annotated[Optional[int], typer.Option("--workers", min=1, help=_shown(
        "Processes that train seed ranges side by side; same result for any.",
        "one per 100 seeds, at most the CPUs"))] = None,
    max_memory: Annotated[Optional[str], typer.Option("--max-memory", help=_shown(
        "Refuse settings whose estimated memory exceeds this, e.g. 4G "
        "(docs/learning.md, Resource preflight).", "the machine's memory"))] = None,
    **settings: Any,
) -> None:
    """Train one finite policy graph per agent, all seeds in one vectorized batch.

    Without --algo and --reward: the default recipe (ppo, original+togo, observing
    vertex+services+clock where its tables fit; on teams no joint search holds, the
    time-to-go bound and a coarser clock; docs/learning.md)."""
    from .learn.train import train_main

    try:
        result = train_main(
            config,
            out,
            resume=resume,
            progress=not quiet,
            workers=workers,
            warn=_warn,
            max_memory=max_memory,
            spec=spec,
            world=world,
            preset=preset,
            **{_TRAIN_SETTING[k]: v for k, v in settings.items()},
        )
    except TltlcError as err:
        raise _fail(err) from None
    if result.note is not None:   # resumed a finished run: says so, changes nothing
        _warn(result.note)
    sys.stdout.write(json.dumps(result.summary(), indent=2, ensure_ascii=False) + "\n")


def _setting_options() -> tuple[list[inspect.Parameter], dict[str, str]]:
    """The options of the settings with a flag (tltlc/train_options.py, generated from the
    settings' declarations), and the setting of each option's parameter."""
    from .train_options import OPTIONS

    kinds: dict[str, type] = {"int": int, "float": float, "str": str}
    completion = {"algo": _choices(ALGOS), "reward": _complete_reward,
                  "observation": _complete_observation}
    params, setting = [], {}
    for flat, flag, kind, default, text, low, complete in OPTIONS:
        extra: dict[str, Any] = {} if low is None else {"min": low}
        if complete is not None:
            extra["autocompletion"] = completion[complete]
        name = flag.lstrip("-").replace("-", "_")
        option = typer.Option(flag, help=_shown(text, default), **extra)
        params.append(inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=None,
                                        annotation=Annotated[Optional[kinds[kind]], option]))
        setting[name] = flat
    return params, setting


def _with_setting_options(command: Any) -> dict[str, str]:
    """Give ``command`` (``train``, whose ``**settings`` receives them) the options of
    :func:`_setting_options`, after ``--config``."""
    params, setting = _setting_options()
    sig = inspect.signature(command, eval_str=True)
    fixed = [p for p in sig.parameters.values() if p.kind is not inspect.Parameter.VAR_KEYWORD]
    at = [p.name for p in fixed].index("config") + 1
    fixed = [p.replace(kind=inspect.Parameter.KEYWORD_ONLY) for p in fixed]
    command.__signature__ = sig.replace(parameters=fixed[:at] + params + fixed[at:])
    command.__annotations__ = {**command.__annotations__,
                               **{p.name: p.annotation for p in params}}
    return setting


_TRAIN_SETTING = _with_setting_options(train_cmd)


@app.command("evaluate")
def evaluate_cmd(
    runs: Annotated[list[str], typer.Argument(help="One or more run folders.")],
    episodes: Annotated[
        int, typer.Option("--episodes", min=1, help="Stochastic rollouts per seed.")
    ] = 100,
    json_out: Annotated[bool, typer.Option("--json", help="Print the report as JSON (one "
                                           "run: an object; several: a list).")] = False,
    spec: Annotated[Optional[str], typer.Option("--spec", help=_shown(
        "The runs' spec file, moved elsewhere (checked by hash).", _RUN_PATH))] = None,
    world: Annotated[Optional[str], typer.Option("--world", help=_shown(
        "The runs' world file, moved elsewhere (checked by hash).", _RUN_PATH))] = None,
    max_memory: Annotated[Optional[str], typer.Option("--max-memory", help=_shown(
        "Refuse settings whose estimated memory exceeds this, e.g. 4G "
        "(docs/learning.md, Resource preflight).", "the machine's memory"))] = None,
) -> None:
    """Evaluate trained runs as deployed (own vertex and memory only) against the optimum."""
    from .learn.evaluate import evaluate_main

    _json[0] = json_out
    try:
        reports, table = evaluate_main(runs, episodes, spec=spec, world=world,
                                       max_memory=max_memory)
    except TltlcError as err:
        raise _fail(err) from None
    if json_out:   # one run: its report; several: the list of their reports
        shown: object = reports[0] if len(runs) == 1 else reports
        sys.stdout.write(json.dumps(shown, indent=2, ensure_ascii=False) + "\n")
    else:
        sys.stdout.write(table + "\n")


@app.command("sweep")
def sweep_cmd(
    sweep_file: Annotated[str, typer.Argument(
        metavar="SWEEP.yaml", help="The sweep file: tasks, configurations, seeds "
        "(docs/scale.md).")],
    executor: Annotated[str, typer.Option("--executor", help=(
        "Where the units of work run: local (processes on this machine) or ray (a Ray "
        "cluster; needs the ray extra of tltlc)."), autocompletion=_choices(EXECUTORS))
    ] = "local",
    address: Annotated[Optional[str], typer.Option("--address", help=_shown(
        "With --executor ray: the cluster to join: auto (the head `ray start --head` "
        "started on this machine), HOST:PORT or ray://HOST:10001.",
        "a local Ray started for this sweep and stopped after it"))] = None,
    out: Annotated[Optional[str], typer.Option("--out", "-o", callback=_output, help=_shown(
        "The sweep's folder: OUT/<task>/<config>/ run folders, summary.md, summary.json.",
        "build/<sweep file name>"))] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Reuse the finished runs in OUT "
                                         "and continue the interrupted ones.")] = False,
    cpus_per_unit: Annotated[Optional[float], typer.Option("--cpus-per-unit", help=_shown(
        "With --executor ray: CPUs each unit of work (a shard's chunk) reserves.", "1"))
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress display (no heartbeat "
                                        "lines when stderr is not a terminal).")] = False,
    max_runs: Annotated[int, typer.Option("--max-runs", min=1, help=(
        "The most runs (tasks x configurations) the sweep file may ask for; counted "
        "before its grid is expanded."))] = MAX_SWEEP_RUNS,
    allow_outside: Annotated[bool, typer.Option("--allow-outside", help=(
        "Let the sweep file name input files outside its own folder (by default each "
        "spec, world and weights file must be in it or below it)."))] = False,
) -> None:
    """Train and evaluate every (task, configuration) of a sweep file, then summarize.

    Each run is OUT/<task>/<config>/, exactly as `tltlc train` writes it (the same bytes
    for any executor and any number of shards); OUT/summary.md and OUT/summary.json put
    the configurations side by side. Ctrl-C keeps what is done (exit code 130); rerun with
    --resume to finish."""
    from .sweep.driver import sweep

    try:
        result = sweep(sweep_file, out, executor=executor, address=address, resume=resume,
                       cpus_per_unit=cpus_per_unit, progress=not quiet, warn=_warn,
                       max_runs=max_runs, allow_outside=allow_outside)
    except TltlcError as err:
        raise _fail(err) from None
    counts = result.counts()
    summary = {"out": str(result.out), "runs": len(result.runs), **counts,
               "seconds": round(result.seconds, 3),
               "files": {k: str(v) for k, v in result.files.items()}}
    sys.stdout.write(json.dumps(summary, indent=2, ensure_ascii=False) + "\n")


# ----------------------------------------------------------------------------- render

render_app = typer.Typer(
    help="Draw an FSPA, a world (with a run's trajectory) or learning curves.",
    no_args_is_help=True,
    context_settings={"help_option_names": ["-h", "--help"]},
)
app.add_typer(render_app, name="render")


def _notes(notes: list[str]) -> None:
    for note in notes:
        sys.stderr.write(note + "\n")


@render_app.command("fspa")
def render_fspa_cmd(
    fspa: Annotated[str, typer.Argument(help="fspa.json (or the folder holding it).")],
    out: Annotated[
        Optional[str],
        typer.Option("-o", "--out", callback=_output, help="OUT.svg, .png, .pdf or .dot "
                     "(default: fspa.svg next to fspa.json; -: SVG on stdout)."),
    ] = None,
    style: Annotated[
        str,
        typer.Option("--style", help="full (every guard), summary (no guards or self-loops, "
                     "one arrow per pair of states) or auto: summary past 400 edges.",
                     autocompletion=_choices(STYLES)),
    ] = "auto",
    timeout: Annotated[
        float, typer.Option("--timeout", help="Seconds Graphviz may take.")
    ] = 120.0,
) -> None:
    """Draw an FSPA with Graphviz: J (and Jw) from the energy files next to fspa.json."""
    from .render.fspa import render_fspa

    try:
        result, notes = render_fspa(fspa, out, style=style, timeout=timeout)
    except TltlcError as err:
        raise _fail(err) from None
    _notes(notes)
    if result.data is not None:   # -o -: the picture alone on stdout
        sys.stdout.write(result.data.decode("utf-8"))
    elif result.rendered:
        typer.echo(result.message())
    else:  # `dot` is missing: the DOT source was written, and how to install Graphviz
        sys.stderr.write(result.message() + "\n")


@render_app.command("world")
def render_world_cmd(
    world: Annotated[str, typer.Argument(help="The world file (YAML).")],
    run: Annotated[
        Optional[str], typer.Option("--run", help="A run folder: draw its greedy trajectory.")
    ] = None,
    seed: Annotated[
        Optional[int],
        typer.Option("--seed", help="The run's seed (default: its first optimal seed in "
                     "report.json, else its first)."),
    ] = None,
    out: Annotated[
        Optional[str],
        typer.Option("-o", "--out", callback=_output, help="OUT.png, .svg or .pdf (default: "
                     "RUN/trajectory-seed<K>.png, or build/<world name>.png)."),
    ] = None,
    spec: Annotated[Optional[str], typer.Option("--spec", help=_shown(
        "With --run: the run's spec file, moved elsewhere (checked by hash).", _RUN_PATH))
    ] = None,
) -> None:
    """Draw a world; with --run, the greedy deployment route of each agent (paper, Fig. 5).

    With --run, WORLD must be the run's world (checked by hash), wherever it lies now."""
    from .render.world import render_world

    try:
        target, tr = render_world(world, out, run, seed, spec=spec)
    except TltlcError as err:
        raise _fail(err) from None
    if tr is None:
        typer.echo(f"wrote {target}")
    else:
        outcome = "success" if tr.success else ("trapped" if tr.trapped else "no success")
        typer.echo(f"wrote {target} (seed {tr.seed}: {outcome} in {tr.steps} steps)")


@render_app.command("curves")
def render_curves_cmd(
    runs: Annotated[list[str], typer.Argument(help="One or more run folders.")],
    out: Annotated[
        Optional[str],
        typer.Option("-o", "--out", callback=_output,
                     help="OUT.png, .svg or .pdf (default: RUN/curves.png, "
                     "or build/curves.png for several runs)."),
    ] = None,
    all_seeds: Annotated[
        bool, typer.Option("--all-seeds", help="Average every seed, not only the optimal ones.")
    ] = False,
    window: Annotated[
        Optional[int],
        typer.Option("--window", min=1, help="Moving-average window in episodes "
                     "(default: episodes // 20, between 1 and 100)."),
    ] = None,
    diagnostics: Annotated[
        bool, typer.Option("--diagnostics", help="Also plot the trap share and the mean Jw "
                           "at the episodes' end, below the curve.")
    ] = False,
) -> None:
    """Averaged learning curves (paper, Fig. 4): the seeds that converged to the optimum."""
    from .render.curves import render_curves

    try:
        target, notes = render_curves(runs, out, all_seeds=all_seeds, window=window,
                                      diagnostics=diagnostics)
    except TltlcError as err:
        raise _fail(err) from None
    _notes(notes)
    typer.echo(f"wrote {target}")
