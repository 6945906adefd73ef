"""Versioned, deterministic artifacts on disk: canonical JSON, hashes, atomic writes."""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from .errors import ArtifactError


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def json_bytes(obj: Any) -> bytes:
    """Canonical JSON: two-space indent, keys in insertion order, UTF-8, final newline."""
    return (json.dumps(obj, indent=2, ensure_ascii=False, allow_nan=False) + "\n").encode("utf-8")


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename,
    so a reader never sees a half-written file, even if the writer is interrupted."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise ArtifactError(
            f"{path}: cannot write here ({exc.strerror})",
            hint="choose an output folder that is not a file",
        ) from None
    except ValueError:  # a NUL byte in the path
        raise ArtifactError(f"{path!r}: not a usable path (it contains a NUL byte)",
                            hint="choose another output path") from None
    try:
        os.fchmod(fd, 0o644)  # mkstemp creates private files; artifacts are for sharing
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError):
            raise ArtifactError(f"{path}: cannot write ({exc.strerror})") from None
        raise


def read_json(path: Path, expected_format: str, versions: tuple[int, ...] = (1,)) -> dict:
    """Read an artifact and check its ``format`` tag and ``version`` (one of ``versions``)."""
    try:
        obj = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ArtifactError(f"{path}: no such file", hint="run `tltlc compile` first") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ArtifactError(f"{path}: not a readable JSON artifact ({exc})") from None
    if not isinstance(obj, dict) or obj.get("format") != expected_format:
        raise ArtifactError(
            f"{path}: not a {expected_format} artifact",
            hint="pass the file written by `tltlc compile`",
        )
    if obj.get("version") not in versions or isinstance(obj.get("version"), bool):
        raise ArtifactError(
            f"{path}: unsupported {expected_format} version {obj.get('version')!r}",
            hint="recompile the spec with this tltlc",
        )
    return obj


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
