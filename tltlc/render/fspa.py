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

Styles: ``full`` is the drawing above; ``summary`` leaves out the guards and self-loops and
draws one arrow per pair of states (:mod:`tltlc.automata.dot`); ``auto`` (the default) is
``full`` up to ``LARGE_PAST_EDGES`` edges and ``summary`` past it, so that a large
automaton is drawn in seconds (the literal paper spec's 90 states and 1292 edges: well
under a second for the summary). ``dot`` runs under a time limit (``timeout``, default
:data:`DOT_TIMEOUT_S`); running past it is a :class:`RenderTimeoutError`, one line that
says so and how to draw less.
"""

from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ..artifacts import read_json, sha256_bytes, write_atomic
from ..automata.dot import LARGE_PAST_EDGES, fspa_to_dot, product_to_dot
from ..automata.fspa import Fspa
from ..automata.serialize import READS, fspa_from_json
from ..errors import ArtifactError
from . import RenderError, output_path

if TYPE_CHECKING:
    from ..automata.product import ProductFspa

FSPA_FORMATS = (".svg", ".png", ".pdf", ".dot")
STYLES = ("auto", "full", "summary")
DOT_TIMEOUT_S = 120.0
STDOUT = "-"
INSTALL_HINT = "install Graphviz (apt-get install graphviz / brew install graphviz)"


class RenderTimeoutError(RenderError):
    """Graphviz ran past its time limit."""


@dataclass(frozen=True)
class FspaRender:
    """What :func:`render_fspa` wrote: ``out`` (the picture, or the DOT source where ``dot``
    is missing) and whether ``dot`` ran; for ``-o -``, ``data`` holds the SVG for stdout."""

    out: Path
    rendered: bool
    target: Path
    style: str = "full"
    data: bytes | None = None

    def message(self) -> str:
        """One line for the user."""
        if self.rendered:
            return f"wrote {self.out}" + (" (summary)" if self.style == "summary" else "")
        fmt = self.target.suffix.lower().lstrip(".")
        return (f"Graphviz `dot` not found: wrote {self.out}; {INSTALL_HINT}, then run "
                f"`dot -T{fmt} {self.out} -o {self.target}`")


# ------------------------------------------------------------------------- inputs


def load_fspa(path: str | Path) -> tuple[Fspa | ProductFspa, bytes, Path]:
    """``fspa.json`` (or a folder holding one) -> (automaton, its bytes, its path); version 3
    gives a decomposed automaton (its components checked by the reader)."""

    p = Path(path)
    if p.is_dir():
        p = p / "fspa.json"
    obj = read_json(p, "tltlc.fspa", READS)
    try:
        fspa = fspa_from_json(obj, str(p))
        if isinstance(fspa, Fspa):
            ids = [s.id for s in fspa.states]
            if ids != list(range(len(ids))) or not 0 <= fspa.initial < len(ids):
                raise ValueError("state ids are not 0..N-1")
    except (KeyError, TypeError, ValueError, AttributeError, IndexError) as exc:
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


def _component_energies(fspa_path: Path, fspa_bytes: bytes, count: int
                        ) -> tuple[list[dict[int, float | None]] | None, str | None]:
    """The components' J tables of ``energy.json`` version 2 beside a version-3
    ``fspa.json``, if it is there and belongs to it; (J per component, note)."""
    p = fspa_path.parent / "energy.json"
    if not p.exists():
        return None, None
    try:
        obj = read_json(p, "tltlc.energy", (2,))
        if obj.get("fspa_sha256") != sha256_bytes(fspa_bytes):
            return None, f"note: {p} belongs to another fspa.json; its J is left out"
        comps = obj["components"]
        if not isinstance(comps, list) or len(comps) != count:
            raise ValueError("one J table per component")
        Js = [{int(k): (None if v is None else float(v)) for k, v in c["J"].items()}
              for c in comps]
    except ArtifactError as err:
        return None, f"note: {err.message}; its J is left out"
    except (KeyError, TypeError, ValueError, AttributeError):
        return None, f"note: {p}: malformed energy table; its J is left out"
    return Js, None


def run_dot(source: str, fmt: str, dot: str, timeout: float = DOT_TIMEOUT_S,
            what: str = "the automaton", hint: str | None = None) -> bytes:
    """``dot -T<fmt>`` on ``source`` (stdin) -> the picture's bytes, within ``timeout``
    seconds (past it, ``dot`` is killed and :class:`RenderTimeoutError` raised)."""
    argv = [dot, f"-T{fmt}"]
    if fmt == "png":
        argv.append("-Gdpi=150")
    try:
        done = subprocess.run(argv, input=source.encode("utf-8"), capture_output=True,
                              timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        raise RenderTimeoutError(f"Graphviz `dot` timed out after {timeout:g} s drawing {what}",
                                 hint=hint or "raise --timeout") from None
    except OSError as exc:
        raise RenderError(f"could not run {dot} ({exc})", hint=INSTALL_HINT) from None
    if done.returncode != 0 or not done.stdout:
        err = done.stderr.decode("utf-8", "replace").strip().splitlines()
        raise RenderError(f"dot -T{fmt} failed" + (f": {err[-1]}" if err else ""),
                          hint="check the Graphviz installation (`dot -V`)")
    return done.stdout


# --------------------------------------------------------------------------- main


def render_fspa(fspa_path: str | Path, out: str | Path | None = None, *,
                style: str = "auto", timeout: float = DOT_TIMEOUT_S
                ) -> tuple[FspaRender, list[str]]:
    """Draw ``fspa_path`` to ``out`` (default: ``fspa.svg`` next to it; ``-``: SVG in the
    result's ``data``, for stdout) in ``style`` (:data:`STYLES`), ``dot`` given ``timeout``
    seconds.

    Returns what was written and notes (energy files left out). Where ``dot`` is missing,
    the DOT source goes to ``out`` with the suffix ``.dot``."""
    if style not in STYLES:
        raise RenderError(f"unknown --style {style!r}", hint="use " + ", ".join(STYLES))
    if not timeout > 0:
        raise RenderError(f"--timeout {timeout:g}: not a positive number of seconds",
                          hint="e.g. --timeout 30")
    fspa, data, path = load_fspa(fspa_path)
    to_stdout = str(out) == STDOUT
    target = (Path("fspa.svg") if to_stdout else
              output_path(out if out is not None else path.with_name("fspa.svg"), FSPA_FORMATS))
    notes: list[str] = []
    if not isinstance(fspa, Fspa):   # decomposed: one cluster per component
        Js, note = _component_energies(path, data, len(fspa.components))
        notes += [note] if note else []
        edges = sum(len(c.edge_pairs()) for c in fspa.components)
        if style == "auto":
            style = "summary" if edges > LARGE_PAST_EDGES else "full"
        source = product_to_dot(fspa, Js, summary=style == "summary")
        what = (f"{len(fspa.components)} components, {sum(c.num_states for c in fspa.components)}"
                f" states and {edges} edges ({style})")
        return _draw(source, target, to_stdout, timeout, what, style, edges), notes
    J, note = _energy_next_to(path, data, "energy.json")
    if note:
        notes.append(note)
    Jw, note = _energy_next_to(path, data, "energy.world.json")
    if note:
        notes.append(note)
    edges = len(fspa.edge_pairs())
    if style == "auto":
        style = "summary" if edges > LARGE_PAST_EDGES else "full"
    source = fspa_to_dot(fspa, J, Jw, summary=style == "summary")
    what = f"{fspa.num_states} states and {edges} edges ({style})"
    return _draw(source, target, to_stdout, timeout, what, style, edges), notes


def _draw(source: str, target: Path, to_stdout: bool, timeout: float, what: str, style: str,
          edges: int) -> FspaRender:
    """Write ``source`` (DOT) to ``target`` as its suffix says, through ``dot``."""
    fmt = target.suffix.lower().lstrip(".")
    if fmt == "dot":
        write_atomic(target, source.encode("utf-8"))
        return FspaRender(target, True, target, style)
    dot = shutil.which("dot")
    if dot is None:
        if to_stdout:
            raise RenderError("Graphviz `dot` not found: no SVG to print", hint=INSTALL_HINT)
        dot_path = target.with_suffix(".dot")
        write_atomic(dot_path, source.encode("utf-8"))
        return FspaRender(dot_path, False, target, style)
    hint = (f"raise --timeout, or write the source with -o {target.with_suffix('.dot').name}"
            " and lay it out elsewhere")
    if style == "full" and edges > LARGE_PAST_EDGES:
        hint = "draw the summary (--style summary), " + hint
    picture = run_dot(source, fmt, dot, timeout, what, hint)
    if to_stdout:
        return FspaRender(Path(STDOUT), True, target, style, picture)
    write_atomic(target, picture)
    return FspaRender(target, True, target, style)
