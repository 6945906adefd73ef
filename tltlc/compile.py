"""The compile stage: spec text -> fspa.json + energy.json + fspa.dot."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from .artifacts import json_bytes, sha256_bytes, write_atomic
from .automata.dot import fspa_to_dot
from .automata.energy import Energy, energy_json
from .automata.fspa import DEFAULT_MAX_STATES, Fspa
from .automata.serialize import fspa_json
from .filenames import path_under, safe_filename
from .logic.syntax import Spec
from .task import task_from_text


@dataclass(frozen=True)
class CompileResult:
    spec: Spec
    fspa: Fspa
    energy: Energy
    out_dir: Path
    files: dict[str, Path]
    seconds: float

    def summary(self) -> dict:
        f = self.fspa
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
        }


def default_out_dir(display_path: str) -> Path:
    """``build/<spec file stem>/``, the stem made safe (:mod:`tltlc.filenames`)."""
    stem = "stdin" if display_path == "<stdin>" else Path(display_path).stem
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
) -> CompileResult:
    """Parse, compile and (with ``write``) store the artifacts atomically in ``out_dir``.

    With a world, every atom must mean something in it (errors point into the spec), and J
    is recomputed over the FSPA edges the world can take (energy.world.json, the Jw reward)."""
    t0 = time.perf_counter()
    task = task_from_text(text, display_path, world_path, weights_path,
                          fspa_max_states=max_states)
    spec, fspa, en = task.spec, task.fspa, task.energy
    out = Path(out_dir) if out_dir is not None else default_out_dir(display_path)
    fspa_data = json_bytes(fspa_json(fspa, display_path, task.sha256["spec"]))
    energy_data = json_bytes(energy_json(en, sha256_bytes(fspa_data)))
    dot_data = fspa_to_dot(fspa, dict(en.J)).encode("utf-8")
    files = {"fspa": out / "fspa.json", "energy": out / "energy.json", "dot": out / "fspa.dot"}
    world_data = None
    if world_path is not None:
        from .product.reach import energy_world_json  # numpy: only with a world (task.py)

        world_data = json_bytes(energy_world_json(task.world_energy(), sha256_bytes(fspa_data),
                                                  world_path, task.sha256["world"]))
        files["energy_world"] = out / "energy.world.json"
    if write:
        write_atomic(files["fspa"], fspa_data)
        write_atomic(files["energy"], energy_data)
        write_atomic(files["dot"], dot_data)
        if world_data is not None:
            write_atomic(files["energy_world"], world_data)
    return CompileResult(spec, fspa, en, out, files, time.perf_counter() - t0)
