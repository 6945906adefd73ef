"""The compile stage: spec text -> fspa.json + energy.json + fspa.dot, or one artifact
(``--format json|dot|hoa``) on stdout or in a file."""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from .artifacts import json_bytes, sha256_bytes, write_atomic
from .automata.decomposed import describe, is_product, product_energy_json, product_satisfiable
from .automata.dot import fspa_to_dot, product_to_dot
from .automata.energy import Energy, energy_json
from .automata.fspa import DEFAULT_MAX_STATES, Fspa
from .automata.guards import diagram_paths
from .automata.hoa import fspa_to_hoa
from .automata.serialize import fspa_json
from .errors import CompileLimitError, TltlcError
from .filenames import path_under, safe_filename
from .logic.syntax import Spec
from .resources import ResourceError
from .task import Task, task_from_text

if TYPE_CHECKING:
    from .automata.product import ProductFspa

#: ``tltlc compile --format``: the one artifact it prints (or writes to ``-o FILE``), and
#: its file name inside a folder given as ``-o DIR``
FORMATS = {"json": "fspa.json", "dot": "fspa.dot", "hoa": "fspa.hoa"}
#: HOA writes every edge's guard; past this many diagram paths (the size of the disjoint
#: cover, which the guards' prime covers stay close to) it is refused (docs/formats.md)
HOA_UP_TO_PATHS = 1_000_000
_FORMATS_HINT = "use json (fspa.json), dot (fspa.dot) or hoa (HOA v1)"
# a line that starts a statement: `-f` text with one is a whole spec (definitions, `spec`)
_STATEMENT = re.compile(r"^\s*(spec\b|[A-Za-z_][A-Za-z0-9_]*\s*:=)", re.M)


@dataclass(frozen=True)
class CompileResult:
    spec: Spec
    fspa: Fspa | ProductFspa
    energy: Energy
    out_dir: Path | None
    files: dict[str, Path]
    seconds: float
    warnings: tuple[str, ...] = ()
    """One line each: an unsatisfiable spec, a world's cells no agent reaches."""
    free_atoms: tuple[str, ...] | None = None
    """Compiled without a world: its atoms, checked against nothing (None with a world)."""
    decompose: str = "auto"
    """``--decompose``: auto, never or always (:func:`tltlc.automata.product.compile_spec`)."""

    def free_atoms_note(self) -> str | None:
        """The line that says which atoms a compile without a world checked against
        nothing (a typo'd atom compiles): None with a world, or with no atom."""
        if not self.free_atoms:
            return None
        n = len(self.free_atoms)
        return (f"note: {self.spec.path}: compiled without a world, so "
                f"{'its atom is' if n == 1 else f'its {n} atoms are'} checked against "
                f"nothing: {_shown(list(self.free_atoms))}; --world FILE checks each "
                "against a world")

    def summary(self) -> dict:
        f = self.fspa
        if not isinstance(f, Fspa):
            return self._product_summary()
        return {
            "spec": self.spec.path,
            "formula": f.formula,
            "predicates": list(f.predicates),
            "states": f.num_states,
            "edges": len(f.edge_pairs()),
            "final": f.finals,
            "absorbing": [s.id for s in f.states if s.absorbing],
            "trap": f.trap,
            "J": {str(k): v for k, v in self.energy.J.items()},
            "trap_value": self.energy.trap_value,
            "files": {k: str(v) for k, v in self.files.items()},
            "seconds": round(self.seconds, 6),
            "free_atoms": None if self.free_atoms is None else list(self.free_atoms),
            "warnings": list(self.warnings),
            "decompose": self.decompose,
            "automaton": describe(f),
        }

    def _product_summary(self) -> dict:
        """A decomposed automaton: ``states`` is the number of product codes (none built);
        edges, final, absorbing, trap and J are per component, under ``components``."""
        f = self.fspa
        assert not isinstance(f, Fspa)
        comps = []
        for c, en, parts in zip(f.components, f.energies, f.parts, strict=True):
            comps.append({"formula": c.formula, "parts": list(parts),
                          "predicates": list(c.predicates), "states": c.num_states,
                          "edges": len(c.edge_pairs()), "final": c.finals,
                          "absorbing": [s.id for s in c.states if s.absorbing],
                          "trap": c.trap, "J": {str(k): v for k, v in en.J.items()},
                          "trap_value": en.trap_value})
        return {
            "spec": self.spec.path,
            "formula": f.formula,
            "predicates": list(f.predicates),
            "states": f.num_codes,
            "edges": None, "final": None, "absorbing": None, "trap": None, "J": None,
            "trap_value": self.energy.trap_value,
            "files": {k: str(v) for k, v in self.files.items()},
            "seconds": round(self.seconds, 6),
            "free_atoms": None if self.free_atoms is None else list(self.free_atoms),
            "warnings": list(self.warnings),
            "decompose": self.decompose,
            "automaton": describe(f),
            "energy_rule": "max",
            "components": comps,
        }


def default_out_dir(display_path: str) -> Path:
    """``build/<spec file stem>/``, the stem made safe (:mod:`tltlc.filenames`)."""
    shown = {"<stdin>": "stdin", "<formula>": "formula"}
    stem = shown.get(display_path) or Path(display_path).stem
    name = safe_filename(stem, what="the spec file's name",
                         hint="pass the output folder with -o DIR")
    return path_under("build", name)


def compile_text(
    text: str,
    display_path: str,
    out_dir: Path | None = None,
    *,
    max_states: int = DEFAULT_MAX_STATES,
    weights_path: str | None = None,
    world_path: str | None = None,
    write: bool = True,
    formula: bool = False,
    decompose: str = "auto",
) -> CompileResult:
    """Parse, compile and (with ``write``) store the artifacts atomically in ``out_dir``.

    With a world, every atom must mean something in it (errors point into the spec), and J
    is recomputed over the FSPA edges the world can take (energy.world.json, the Jw reward);
    where that world search would not fit the memory limit, energy.world.json is skipped
    with one warning line (the result's ``warnings``) and the rest is written.
    With ``formula``, ``text`` is one formula (``tltlc compile -f``), not a spec file.
    ``decompose``: whether the automaton is kept as its conjuncts' components (auto, never,
    always: :func:`tltlc.automata.product.compile_spec`)."""
    t0 = time.perf_counter()
    task = _task(text, display_path, max_states, weights_path, world_path, formula, decompose)
    spec, fspa, en = task.spec, task.fspa, task.energy
    out = Path(out_dir) if out_dir is not None else default_out_dir(display_path)
    fspa_data = artifact_bytes(task, "json")
    energy_data = json_bytes(
        product_energy_json(fspa, sha256_bytes(fspa_data), en.trap_value)
        if not isinstance(fspa, Fspa) else energy_json(en, sha256_bytes(fspa_data)))
    dot_data = artifact_bytes(task, "dot")
    files = {"fspa": out / "fspa.json", "energy": out / "energy.json", "dot": out / "fspa.dot"}
    world_data = None
    skipped = _decomposed_world_note(task, world_path)
    if world_path is not None and skipped is None:
        from .product.reach import energy_world_json  # numpy: only with a world (task.py)

        try:
            world_data = json_bytes(energy_world_json(task.world_energy(),
                                                      sha256_bytes(fspa_data), world_path,
                                                      task.sha256["world"]))
            files["energy_world"] = out / "energy.world.json"
        except ResourceError as err:   # its world search would not fit: the rest is written
            skipped = _skipped_world_energy(err, out / "energy.world.json", write)
    if write:
        write_atomic(files["fspa"], fspa_data)
        write_atomic(files["energy"], energy_data)
        write_atomic(files["dot"], dot_data)
        if world_data is not None:
            write_atomic(files["energy_world"], world_data)
        elif skipped is not None:   # an earlier compile's file would not belong to these
            (out / "energy.world.json").unlink(missing_ok=True)
    warned, free = _findings(task, display_path, world_path)
    if skipped is not None:
        warned = (*warned, skipped)
    return CompileResult(spec, fspa, en, out, files, time.perf_counter() - t0, warned, free,
                         decompose)


def _decomposed_world_note(task: Task, world_path: str | None) -> str | None:
    """The note of a compile with a world whose automaton is decomposed: energy.world.json
    (J over the FSPA edges the world can take) searches one automaton's states, which a
    product never builds, so it is not written (None: write it)."""
    if world_path is None or not is_product(task.fspa):
        return None
    return (f"note: {world_path}: energy.world.json is not written: the automaton is "
            f"decomposed ({describe(task.fspa)}) and the world search walks one automaton; "
            "--decompose never writes it")


def _skipped_world_energy(err: ResourceError, target: Path, write: bool) -> str:
    """The one warning line of a ``compile --world`` whose world energy's search would not
    fit the memory limit (docs/performance.md, "Memory: every world search behind the
    preflight"): energy.world.json is not written (and an older one in the folder is
    removed), the other artifacts are, and the command exits 0."""
    old = " (the folder's older one is removed)" if write and target.exists() else ""
    hint = f"; {err.hint}" if err.hint else ""
    return (f"warning: {target} not written{old}: {err.message}; the other files are "
            f"written, and training with a reward without Jw or phi needs none{hint}")


MAX_SHOWN = 12   # atoms or cells a line names


def _shown(items: list[str]) -> str:
    more = len(items) - MAX_SHOWN
    return ", ".join(items[:MAX_SHOWN]) + (f" and {more} more" if more > 0 else "")


def _findings(task: Task, display_path: str, world_path: str | None
              ) -> tuple[tuple[str, ...], tuple[str, ...] | None]:
    """(warnings, free atoms) of a compile: an unsatisfiable spec; with a world, its cells
    no agent can reach; without one, the atoms nothing checked (a typo compiles)."""
    from .automata.fspa import satisfiable

    warnings: list[str] = []
    fspa = task.fspa
    if not (satisfiable(fspa) if isinstance(fspa, Fspa) else
            product_satisfiable(fspa) is not False):
        warnings.append(f"warning: {display_path}: the spec is unsatisfiable: no trace "
                        "satisfies it (no final state of its automaton is reachable); "
                        "`tltlc check` says more")
    if world_path is None:
        return tuple(warnings), tuple(task.fspa.predicates)
    from .world.graph import unreachable_text  # numpy: only with a world

    cells = unreachable_text(task.need_world(), MAX_SHOWN)
    if cells is not None:
        warnings.append(f"warning: {world_path}: {cells}; block them (grid: blocked) or "
                        "remove them, or open a way to them")
    return tuple(warnings), None


def _task(text: str, display_path: str, max_states: int, weights_path: str | None,
          world_path: str | None, formula: bool, decompose: str = "auto") -> Task:
    if formula and not text.strip():
        raise TltlcError("-f got an empty formula", hint="write one, e.g. -f 'F a & G b'")
    from .automata.product import DECOMPOSE_MODES  # numpy: loaded with the product

    if decompose not in DECOMPOSE_MODES:
        raise TltlcError(f"unknown --decompose {decompose!r}", hint="use auto, never or always")
    return task_from_text(text, display_path, world_path, weights_path,
                          fspa_max_states=max_states,
                          formula=formula and _STATEMENT.search(text) is None,
                          decompose=decompose)


def artifact_bytes(task: Task, fmt: str) -> bytes:
    """The artifact ``fmt`` of :data:`FORMATS`: fspa.json, fspa.dot (with J) or HOA v1."""
    if fmt == "json":
        return json_bytes(fspa_json(task.fspa, task.spec_path, task.sha256["spec"]))
    fspa = task.fspa
    if not isinstance(fspa, Fspa):   # decomposed: its components
        if fmt == "dot":
            return product_to_dot(fspa, [dict(en.J) for en in fspa.energies]).encode("utf-8")
        if fmt == "hoa":
            raise TltlcError(f"{task.spec_path}: HOA holds one automaton, and this spec's is "
                             f"decomposed ({describe(fspa)})",
                             hint="write --decompose never to print the monolithic automaton")
        raise TltlcError(f"unknown --format {fmt!r}", hint=_FORMATS_HINT)
    if fmt == "dot":
        return fspa_to_dot(fspa, dict(task.energy.J)).encode("utf-8")
    if fmt == "hoa":
        paths = diagram_paths(fspa.diagram)
        if paths > HOA_UP_TO_PATHS:   # HOA has no other way to give an edge than its guard
            raise CompileLimitError(
                f"{task.spec_path}: the automaton's guards are too large to print as HOA "
                f"({paths:,} diagram paths, more than {HOA_UP_TO_PATHS:,})",
                hint="fspa.json (--format json) carries the automaton as its node table")
        return fspa_to_hoa(fspa).encode("utf-8")
    raise TltlcError(f"unknown --format {fmt!r}", hint=_FORMATS_HINT)


def compile_artifact(
    text: str,
    display_path: str,
    fmt: str,
    out: Path | None = None,
    *,
    max_states: int = DEFAULT_MAX_STATES,
    weights_path: str | None = None,
    world_path: str | None = None,
    formula: bool = False,
    decompose: str = "auto",
) -> tuple[CompileResult, bytes]:
    """Parse and compile, then make the one artifact ``fmt`` (:data:`FORMATS`): its bytes,
    written atomically to ``out`` when given (an existing folder gets ``out/<file name>``),
    else left to the caller (stdout). With a world, its atoms are checked; nothing else is
    written (energy.world.json belongs to a compile into a folder)."""
    if fmt not in FORMATS:   # before the work
        raise TltlcError(f"unknown --format {fmt!r}", hint=_FORMATS_HINT)
    t0 = time.perf_counter()
    task = _task(text, display_path, max_states, weights_path, world_path, formula, decompose)
    data = artifact_bytes(task, fmt)
    files = {}
    if out is not None:
        target = Path(out) / FORMATS[fmt] if Path(out).is_dir() else Path(out)
        write_atomic(target, data)
        files[fmt] = target
    result = CompileResult(task.spec, task.fspa, task.energy,
                           None if out is None else files[fmt].parent, files,
                           time.perf_counter() - t0, *_findings(task, display_path, world_path),
                           decompose)
    return result, data
