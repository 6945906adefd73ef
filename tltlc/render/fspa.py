"""Draw an FSPA (``fspa.json``) with Graphviz's ``dot``: ``tltlc render fspa``.

The drawing: an arrow into the initial state, final states double-circled (green), the
trap red and labelled ``trap`` (and the edges into it red), each state's energy ``J`` (from
``energy.json`` next to ``fspa.json``) and ``Jw`` (from ``energy.world.json``), when present,
in small type under its id -- inside the circle, where Graphviz's external labels would
overlap the edges --, guards in Unicode (``go(s1) ∧ ¬do(s1)``, each cube on its own line,
``∨`` in front of all but the first, at most three literals a line), the edges leaving one
state in one colour (so that a guard can be matched with its edge), self-loops light grey
and dashed. ``dot`` runs as a subprocess (an argument list, no shell). Where it is missing, the
DOT source is written next to the output and :func:`render_fspa` says how to install it.
"""

from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

from ..artifacts import read_json, sha256_bytes, write_atomic
from ..automata.fspa import Fspa
from ..errors import ArtifactError
from . import RenderError, output_path

FSPA_FORMATS = (".svg", ".png", ".pdf", ".dot")
DOT_TIMEOUT_S = 120
INSTALL_HINT = "install Graphviz (apt-get install graphviz / brew install graphviz)"
FONT = "DejaVu Sans"
LITERALS_PER_LINE = 3
TRAP_COLOR = "red"
TRAP_FILL = "#fde4e4"
TRAP_EDGE_COLOR = "#d62728"
FINAL_COLOR = "#2e7d32"
FINAL_FILL = "#e3f4e3"
LOOP_COLOR = "gray65"
LOOP_FONT_COLOR = "gray45"
# dark, mutually distinct colours; no red and no light grey (they mean trap and self-loop)
EDGE_COLORS = ("#1f5fa8", "#2e8b2e", "#7b3fa0", "#8c564b", "#00838f", "#d9730d",
               "#455a64", "#7a7a00", "#000000", "#3949ab")


@dataclass(frozen=True)
class FspaRender:
    """What :func:`render_fspa` wrote: ``out`` (the picture, or the DOT source where ``dot``
    is missing) and whether ``dot`` ran."""

    out: Path
    rendered: bool
    target: Path

    def message(self) -> str:
        """One line for the user."""
        if self.rendered:
            return f"wrote {self.out}"
        fmt = self.target.suffix.lower().lstrip(".")
        return (f"Graphviz `dot` not found: wrote {self.out}; {INSTALL_HINT}, then run "
                f"`dot -T{fmt} {self.out} -o {self.target}`")


# ------------------------------------------------------------------------- inputs


def load_fspa(path: str | Path) -> tuple[Fspa, bytes, Path]:
    """``fspa.json`` (or a folder holding one) -> (automaton, its bytes, its path)."""
    from ..automata.serialize import fspa_from_json

    p = Path(path)
    if p.is_dir():
        p = p / "fspa.json"
    obj = read_json(p, "tltlc.fspa")
    try:
        fspa = fspa_from_json(obj)
        ids = [s.id for s in fspa.states]
        if ids != list(range(len(ids))) or not 0 <= fspa.initial < len(ids):
            raise ValueError("state ids are not 0..N-1")
        for e in fspa.edges:
            if not (0 <= e.source < len(ids) and 0 <= e.target < len(ids)):
                raise ValueError(f"edge {e.source}->{e.target} names an unknown state")
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise ArtifactError(f"{p}: malformed tltlc.fspa artifact ({exc!s})",
                            hint="recompile the spec with `tltlc compile`") from None
    return fspa, p.read_bytes(), p


def _energy_next_to(fspa_path: Path, fspa_bytes: bytes, name: str
                    ) -> tuple[dict[int, float | None] | None, str | None]:
    """J of ``name`` beside ``fspa.json`` if it is there and belongs to it; (J, note)."""
    p = fspa_path.parent / name
    if not p.exists():
        return None, None
    try:
        obj = read_json(p, "tltlc.energy")
        if obj.get("fspa_sha256") != sha256_bytes(fspa_bytes):
            return None, f"note: {p} belongs to another fspa.json; its J is left out"
        J = {int(k): (None if v is None else float(v)) for k, v in obj["J"].items()}
    except ArtifactError as err:
        return None, f"note: {err.message}; its J is left out"
    except (KeyError, TypeError, ValueError, AttributeError):
        return None, f"note: {p}: malformed energy table; its J is left out"
    return J, None


# ---------------------------------------------------------------------------- DOT


def _esc(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')


def _q(text: str) -> str:
    return '"' + _esc(text) + '"'


def _left_lines(lines: list[str]) -> str:
    """A DOT string of left-justified lines (each ends with ``\\l``)."""
    return '"' + "".join(_esc(line) + "\\l" for line in lines) + '"'


def _literal(atom: str, value: bool) -> str:
    return atom if value else "¬" + atom


def guard_text(dnf: tuple[tuple[tuple[str, bool], ...], ...], predicates: tuple[str, ...],
               per_line: int = LITERALS_PER_LINE) -> list[str]:
    """A guard as lines of Unicode: each cube starts a line, ``∨`` in front of all but the
    first; literals in the order of ``predicates``, joined by ``∧``, at most ``per_line``
    of them on a line (a longer cube goes on, indented, on the next). ``true`` for the
    empty cube."""
    order = {a: k for k, a in enumerate(predicates)}
    lines = []
    for k, cube in enumerate(dnf):
        lits = [_literal(a, v) for a, v in sorted(cube, key=lambda av: order.get(av[0], 0))]
        chunks = [lits[i:i + per_line] for i in range(0, len(lits), per_line)] or [["true"]]
        for j, chunk in enumerate(chunks):
            text = " ∧ ".join(chunk)
            if j == 0:
                lines.append(text if k == 0 else "∨ " + text)
            else:
                lines.append("   ∧ " + text)
    return lines or ["false"]


def _num(v: float | None) -> str:
    return "∞" if v is None else f"{v:g}"


def _state_label(sid: int, trap: bool, J: dict[int, float | None] | None,
                 Jw: dict[int, float | None] | None) -> str:
    """An HTML-like label: the id, and under it (smaller) ``J`` and ``Jw``."""
    small = []
    if J is not None:
        small.append(f"J={_num(J.get(sid))}")
    if Jw is not None:
        small.append(f"Jw={_num(Jw.get(sid))}")
    color = TRAP_COLOR if trap else "gray25"
    text = f'<font point-size="15"><b>{sid}</b></font>'
    if small:
        text += f'<br/><font point-size="8" color="{color}">' + "<br/>".join(small) + "</font>"
    return "<" + text + ">"


def fspa_to_dot(fspa: Fspa, J: dict[int, float | None] | None = None,
                Jw: dict[int, float | None] | None = None) -> str:
    """The Graphviz source of the drawing (deterministic: states and edges in file order).

    Edges leaving one state share a colour (their guards too), so that a guard can be told
    to belong to its edge; edges into the trap are red, self-loops light grey and dashed."""
    size = 0.5 if J is None and Jw is None else (0.62 if J is None or Jw is None else 0.72)
    lines = [
        "digraph fspa {",
        "  rankdir=LR;",
        "  nodesep=0.3; ranksep=1.1; newrank=true;",
        f'  graph [fontname="{FONT}", fontsize=11];',
        f'  node [shape=circle, fontname="{FONT}", width={size}, fixedsize=true,'
        ' style=filled, fillcolor=white, penwidth=1.4];',
        f'  edge [fontname="{FONT}", fontsize=9, arrowsize=0.7, penwidth=1.1];',
        '  __init [shape=point, label="", width=0.08, style=filled, fillcolor=black];',
        f"  __init -> q{fspa.initial} [penwidth=1.4];",
    ]
    for s in fspa.states:
        attrs = [f"label={_state_label(s.id, s.trap, J, Jw)}"]
        if s.final:
            attrs.append(f'shape=doublecircle, width={size + 0.08}, color="{FINAL_COLOR}", '
                         f'fillcolor="{FINAL_FILL}"')
        if s.trap:
            attrs.append(f'color={TRAP_COLOR}, fontcolor={TRAP_COLOR}, fillcolor="{TRAP_FILL}",'
                         ' penwidth=2.2, xlabel=<<font color="red">trap</font>>')
        lines.append(f"  q{s.id} [{', '.join(attrs)}];")
    trap = {s.id for s in fspa.states if s.trap}
    sources = sorted({e.source for e in fspa.edges if e.source != e.target})
    colour = {q: EDGE_COLORS[k % len(EDGE_COLORS)] for k, q in enumerate(sources)}
    for e in fspa.edges:
        attrs = [f"label={_left_lines(guard_text(e.dnf, fspa.predicates))}"]
        if e.source == e.target:
            attrs.append(f"style=dashed, color={LOOP_COLOR}, fontcolor={LOOP_FONT_COLOR}, "
                         "fontsize=8, arrowsize=0.5")
        elif e.target in trap:
            attrs.append(f'color="{TRAP_EDGE_COLOR}", fontcolor="{TRAP_EDGE_COLOR}"')
        else:
            attrs.append(f'color="{colour[e.source]}", fontcolor="{colour[e.source]}"')
        lines.append(f"  q{e.source} -> q{e.target} [{', '.join(attrs)}];")
    lines.append("}")
    return "\n".join(lines) + "\n"


def run_dot(source: str, fmt: str, dot: str) -> bytes:
    """``dot -T<fmt>`` on ``source`` (stdin) -> the picture's bytes."""
    argv = [dot, f"-T{fmt}"]
    if fmt == "png":
        argv.append("-Gdpi=150")
    try:
        done = subprocess.run(argv, input=source.encode("utf-8"), capture_output=True,
                              timeout=DOT_TIMEOUT_S, check=False)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise RenderError(f"could not run {dot} ({exc})", hint=INSTALL_HINT) from None
    if done.returncode != 0 or not done.stdout:
        err = done.stderr.decode("utf-8", "replace").strip().splitlines()
        raise RenderError(f"dot -T{fmt} failed" + (f": {err[-1]}" if err else ""),
                          hint="check the Graphviz installation (`dot -V`)")
    return done.stdout


# --------------------------------------------------------------------------- main


def render_fspa(fspa_path: str | Path, out: str | Path | None = None
                ) -> tuple[FspaRender, list[str]]:
    """Draw ``fspa_path`` to ``out`` (default: ``fspa.svg`` next to it).

    Returns what was written and notes (energy files left out). Where ``dot`` is missing,
    the DOT source goes to ``out`` with the suffix ``.dot``."""
    fspa, data, path = load_fspa(fspa_path)
    target = output_path(out if out is not None else path.with_name("fspa.svg"),
                         FSPA_FORMATS)
    notes = []
    J, note = _energy_next_to(path, data, "energy.json")
    if note:
        notes.append(note)
    Jw, note = _energy_next_to(path, data, "energy.world.json")
    if note:
        notes.append(note)
    source = fspa_to_dot(fspa, J, Jw)
    fmt = target.suffix.lower().lstrip(".")
    if fmt == "dot":
        write_atomic(target, source.encode("utf-8"))
        return FspaRender(target, True, target), notes
    dot = shutil.which("dot")
    if dot is None:
        dot_path = target.with_suffix(".dot")
        write_atomic(dot_path, source.encode("utf-8"))
        return FspaRender(dot_path, False, target), notes
    write_atomic(target, run_dot(source, fmt, dot))
    return FspaRender(target, True, target), notes
