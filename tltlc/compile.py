"""The compile stage: spec text -> fspa.json + energy.json + fspa.dot."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from .artifacts import json_bytes, sha256_bytes, write_atomic
from .automata.energy import Energy, Weights, energy, energy_json, load_weights
from .automata.fspa import DEFAULT_MAX_STATES, Fspa, compile_formula
from .automata.serialize import fspa_dot, fspa_json
from .errors import ArtifactError
from .filenames import path_under, safe_filename
from .logic.parse import parse_spec
from .logic.syntax import Spec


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
            "edges": len(f.edges),
            "final": f.finals,
            "absorbing": [s.id for s in f.states if s.absorbing],
            "trap": f.trap,
            "J": {str(k): v for k, v in self.energy.J.items()},
            "trap_value": self.energy.trap_value,
            "files": {k: str(v) for k, v in self.files.items()},
            "seconds": round(self.seconds, 6),
        }


def read_source(spec_path: str, stdin_text: str | None = None) -> tuple[str, str]:
    """(text, display path) of a spec file, or of standard input for ``-``."""
    if spec_path == "-":
        return (stdin_text or ""), "<stdin>"
    try:
        return Path(spec_path).read_text(encoding="utf-8"), spec_path
    except FileNotFoundError:
        raise ArtifactError(
            f"{spec_path}: no such spec file",
            hint="check the path; use - to read the spec from stdin",
        ) from None
    except UnicodeDecodeError:
        raise ArtifactError(f"{spec_path}: not a UTF-8 text file") from None
    except OSError as exc:
        raise ArtifactError(f"{spec_path}: cannot read ({exc.strerror})") from None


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
    """Parse, compile and (with ``write``) store the artifacts atomically in ``out_dir``."""
    t0 = time.perf_counter()
    spec = parse_spec(text, display_path)
    fspa = compile_formula(spec.formula, max_states=max_states)
    weights = load_weights(Path(weights_path), fspa) if weights_path else Weights()
    en = energy(fspa, weights)
    out = Path(out_dir) if out_dir is not None else default_out_dir(display_path)
    fspa_data = json_bytes(fspa_json(fspa, display_path, sha256_bytes(text.encode("utf-8"))))
    energy_data = json_bytes(energy_json(en, sha256_bytes(fspa_data)))
    dot_data = fspa_dot(fspa, en).encode("utf-8")
    files = {"fspa": out / "fspa.json", "energy": out / "energy.json", "dot": out / "fspa.dot"}
    world_data = None
    if world_path is not None:
        # every atom must mean something in the world (errors point into the spec), and J is
        # recomputed over the FSPA edges the world can take (energy.world.json, the Jw reward)
        from .game.planner import energy_world_json, world_energy
        from .world.load import load_world
        from .world.predicates import check_spec_against_world

        world = load_world(world_path)
        check_spec_against_world(spec, world, spec_path=display_path)
        world_bytes = Path(world_path).read_bytes()
        en_w = world_energy(world, fspa, weights)  # the planner's own search bound
        world_data = json_bytes(
            energy_world_json(en_w, sha256_bytes(fspa_data), world_path, sha256_bytes(world_bytes))
        )
        files["energy_world"] = out / "energy.world.json"
    if write:
        write_atomic(files["fspa"], fspa_data)
        write_atomic(files["energy"], energy_data)
        write_atomic(files["dot"], dot_data)
        if world_data is not None:
            write_atomic(files["energy_world"], world_data)
    return CompileResult(spec, fspa, en, out, files, time.perf_counter() - t0)
