"""Versioned, deterministic artifacts on disk: canonical JSON, hashes, atomic writes."""

from __future__ import annotations

import errno
import hashlib
import json
import os
import re
import stat
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

from .errors import ArtifactError
from .limits import (
    MAX_INPUT_BYTES,
    Refused,
    clip,
    file_kind,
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


TMP_SUFFIX = ".tmp"
# write_atomic's temporary files: "." + the target's name + "." + mkstemp's 8 characters + ".tmp"
_TMP_NAME = re.compile(r"\..+\.[a-z0-9_]{8}" + re.escape(TMP_SUFFIX))


def check_target(path: Path) -> None:
    """Refuse to replace ``path`` unless it is a regular file or does not exist: a device
    (``/dev/null``), a FIFO, a socket, a folder or a symbolic link at an output path is an
    :class:`ArtifactError` that says what it is; the path's own problems (a name too long,
    a NUL byte) are one too."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    except (OSError, ValueError) as exc:
        raise _unusable(path, exc) from None
    if not stat.S_ISREG(st.st_mode):
        raise ArtifactError(f"{path}: is {file_kind(st.st_mode)}; tltlc writes its outputs "
                            "only as regular files and replaces nothing else",
                            hint="choose another output path (or remove what is there)")


def _unusable(path: Path, exc: BaseException) -> ArtifactError:
    if isinstance(exc, ValueError):   # a NUL byte in the path
        return ArtifactError(f"{clip(repr(str(path)))}: not a usable path (it contains a NUL "
                             "byte)", hint="choose another output path")
    assert isinstance(exc, OSError)
    if exc.errno == errno.ENAMETOOLONG:
        return ArtifactError(f"{clip(str(path))}: the path is too long for the file system "
                             f"({len(os.fsencode(str(path)))} bytes)",
                             hint="choose a shorter output path (at most 255 bytes a name)")
    return ArtifactError(f"{clip(str(path))}: cannot write here ({exc.strerror or exc})",
                         hint="choose an output folder that is not a file")


def write_atomic(path: Path, data: bytes | Callable[[BinaryIO], None]) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename,
    so a reader never sees a half-written file, even if the writer is interrupted.
    ``data`` is the bytes, or a function that writes them to the open file (a large npz,
    without building it in memory first). The rename goes only over a regular file or
    nothing (:func:`check_target`, before the write and again just before the rename); a
    full disk or an I/O error is an :class:`ArtifactError`, and the temporary file goes."""
    path = Path(path)
    check_target(path)
    _remove_abandoned(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TMP_SUFFIX, dir=path.parent)
    except (OSError, ValueError) as exc:
        raise _unusable(path, exc) from None
    try:
        os.fchmod(fd, 0o644)  # mkstemp creates private files; artifacts are for sharing
        with os.fdopen(fd, "wb") as fh:
            if callable(data):
                data(fh)
            else:
                fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        check_target(path)
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError):
            raise ArtifactError(f"{path}: cannot write ({exc.strerror or exc})",
                                hint="free space on that disk, or choose another output "
                                "folder" if exc.errno in (errno.ENOSPC, errno.EDQUOT)
                                else None) from None
        raise


ABANDONED_SECONDS = 600   # a temporary file of the same target this old is a killed write's


def _remove_abandoned(path: Path) -> None:
    """Remove the temporary files of earlier writes of ``path`` itself that were killed
    (``.NAME.XXXXXXXX.tmp``, regular files of this user, untouched for
    :data:`ABANDONED_SECONDS`): a folder without a lock (compile's, render's) gets them
    back on its next write. A live writer of the same target writes for seconds, not ten
    minutes; a run folder's own are removed at once by the holder of its lock
    (:func:`remove_stale_temporaries`)."""
    old = time.time() - ABANDONED_SECONDS
    _remove_temporaries(path.parent, path.name, lambda st: st.st_uid == os.geteuid()
                        and st.st_mtime < old)


def remove_stale_temporaries(folder: Path) -> list[Path]:
    """Remove the temporary files that :func:`write_atomic` left in ``folder`` when its
    process was killed mid-write (``.NAME.XXXXXXXX.tmp``, regular files only, never
    through a link); returns them. Call it only while holding the folder's lock (a
    training's run folder, a sweep's output folder): another writer's live temporary file
    would go too."""
    return _remove_temporaries(folder, None, lambda st: True)


def _remove_temporaries(folder: Path, name: str | None,
                        stale: Callable[[os.stat_result], bool]) -> list[Path]:
    """Remove the regular files in ``folder`` named as :func:`write_atomic`'s temporary
    files (of the target ``name``, or of any) for which ``stale`` holds; never through a
    link, and a folder that cannot be read is left alone."""
    pattern = _TMP_NAME if name is None else re.compile(
        re.escape(f".{name}.") + r"[a-z0-9_]{8}" + re.escape(TMP_SUFFIX))
    removed: list[Path] = []
    try:
        entries = list(os.scandir(folder))
    except OSError:   # no folder yet (write_atomic's mkdir follows), or one we cannot read
        return removed
    for entry in entries:
        if not pattern.fullmatch(entry.name):
            continue
        try:
            st = entry.stat(follow_symlinks=False)
            if stat.S_ISREG(st.st_mode) and stale(st):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except OSError:
            continue
    return removed
    for entry in entries:
        if not _TMP_NAME.fullmatch(entry.name):
            continue
        try:
            if entry.is_file(follow_symlinks=False):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except OSError:
            continue
    return removed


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
