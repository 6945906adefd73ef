"""Versioned, deterministic artifacts on disk: canonical JSON, hashes, atomic writes."""

from __future__ import annotations

import hashlib
import json
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

from .errors import ArtifactError
from .limits import (
    MAX_INPUT_BYTES,
    Refused,
    clip,
    json_loads,
    read_limited,
    size_text,
    text_limited,
)


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def json_bytes(obj: Any) -> bytes:
    """Canonical JSON: two-space indent, keys in insertion order, UTF-8, final newline."""
    return (json.dumps(obj, indent=2, ensure_ascii=False, allow_nan=False) + "\n").encode("utf-8")


def write_atomic(path: Path, data: bytes | Callable[[BinaryIO], None]) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename,
    so a reader never sees a half-written file, even if the writer is interrupted.
    ``data`` is the bytes, or a function that writes them to the open file (a large npz,
    without building it in memory first)."""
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
            if callable(data):
                data(fh)
            else:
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


def load_json_file(path: Path, what: str = "JSON artifact", *,
                   missing_hint: str = "run `tltlc compile` first") -> Any:
    """A JSON file, read within the bounds of :mod:`tltlc.limits` (a regular file, at most
    16 MiB, at most 64 levels deep, no NaN); every problem is an :class:`ArtifactError` that
    names the file."""
    try:
        return json_loads(read_limited(path))
    except FileNotFoundError:
        raise ArtifactError(f"{path}: no such file", hint=missing_hint) from None
    except OSError as exc:
        raise ArtifactError(f"{path}: cannot read the {what} ({exc.strerror or exc})") \
            from None
    except Refused as exc:
        raise ArtifactError(f"{path}: not a readable {what} ({exc.reason})") from None


def read_json(path: Path, expected_format: str, versions: tuple[int, ...] = (1,)) -> dict:
    """Read an artifact and check its ``format`` tag and ``version`` (one of ``versions``)."""
    obj = load_json_file(path)
    if not isinstance(obj, dict) or obj.get("format") != expected_format:
        raise ArtifactError(
            f"{path}: not a {expected_format} artifact",
            hint="pass the file written by `tltlc compile`",
        )
    if obj.get("version") not in versions or isinstance(obj.get("version"), bool):
        raise ArtifactError(
            f"{path}: unsupported {expected_format} version {clip(repr(obj.get('version')))}",
            hint="recompile the spec with this tltlc",
        )
    return obj


def read_stdin(stream: Any = None) -> str:
    """Standard input as text, at most :data:`tltlc.limits.MAX_INPUT_BYTES` (read in
    bytes, so ``/dev/zero`` on stdin stops at the bound); a closed or missing stdin is an
    error, not an AttributeError."""
    stream = sys.stdin if stream is None else stream
    raw = getattr(stream, "buffer", None)
    if stream is None or raw is None:
        raise ArtifactError("<stdin>: there is no standard input to read the spec from",
                            hint="pass a spec file instead of -")
    try:
        data = raw.read(MAX_INPUT_BYTES + 1)
    except (OSError, ValueError) as exc:
        raise ArtifactError(f"<stdin>: cannot read the spec ({exc})",
                            hint="pass a spec file instead of -") from None
    if len(data) > MAX_INPUT_BYTES:
        raise ArtifactError(f"<stdin>: the spec is larger than the limit of "
                            f"{size_text(MAX_INPUT_BYTES)}", hint="pass a smaller spec")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ArtifactError(f"<stdin>: the spec is not UTF-8 text (byte {exc.start})") \
            from None


def read_source(spec_path: str, stdin_text: str | None = None) -> tuple[str, str]:
    """(text, display path) of a spec file, or of standard input for ``-``; at most
    :data:`tltlc.limits.MAX_INPUT_BYTES`, and only from a regular file."""
    if spec_path == "-":
        try:
            return text_limited(stdin_text or ""), "<stdin>"
        except Refused as exc:
            raise ArtifactError(f"<stdin>: cannot read the spec ({exc.reason})") from None
    try:
        data = read_limited(spec_path)
    except FileNotFoundError:
        raise ArtifactError(
            f"{spec_path}: no such spec file",
            hint="check the path; use - to read the spec from stdin",
        ) from None
    except Refused as exc:
        raise ArtifactError(f"{spec_path}: cannot read the spec ({exc.reason})",
                            hint="pass a spec file; use - to read the spec from stdin") \
            from None
    except OSError as exc:
        raise ArtifactError(f"{spec_path}: cannot read ({exc.strerror})") from None
    except ValueError:  # a NUL byte in the path
        raise ArtifactError(f"{spec_path!r}: not a usable path (it contains a NUL byte)") \
            from None
    try:
        return data.decode("utf-8"), spec_path
    except UnicodeDecodeError:
        raise ArtifactError(f"{spec_path}: not a UTF-8 text file") from None
