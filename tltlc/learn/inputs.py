"""A run's input files sent by value with its work units (docs/scale.md, "What travels").

A worker of a stateless executor (Ray) may run on a node that does not have the driver's
files. :func:`with_inputs` adds the bytes of the settings' ``spec``, ``world`` and
``weights`` files to the settings (``TrainConfig.to_json()``) under :data:`KEY`; on the
worker, :func:`resolved` writes each file once into the user's input cache,
``<cache>/<sha256>/<file name>``, and returns the settings with the paths pointing there.
The task compiled from the copies is the one compiled from the originals (the same bytes;
the file name is kept, so messages read the same).

The cache (:func:`cache_dir`; docs/security.md, "The input cache") is
``$XDG_CACHE_HOME/tltlc/inputs`` (when ``XDG_CACHE_HOME`` is absolute) or
``~/.cache/tltlc/inputs``, never a predictable name in a shared temporary folder: another
local user could plant a file, a FIFO, a link or their own bytes there. It is opened one
folder at a time from ``/`` through directory descriptors, without following links, and
used only if every folder on the way is one that no other user can change: the folders
above the cache owned by root or by you and not writable by group or others (unless
sticky, like ``/tmp``), tltlc's own (``tltlc``, ``inputs``, each ``<sha256>``) real folders
of yours, created 0700 and not writable by group or others. A plant in tltlc's own folders
is refused (:class:`~tltlc.errors.ArtifactError`, naming the folder); a home cache that
cannot be created, or whose parents others could change, is replaced by a fresh
``mkdtemp`` folder of this process (0700, removed at exit). Every read verifies the
file's SHA-256 and rewrites a wrong one atomically; the path handed back names bytes that
were verified, in a folder only this user can write, so nobody else can change them before
the worker reads them.
"""

from __future__ import annotations

import atexit
import hashlib
import os
import secrets
import shutil
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..artifacts import write_atomic
from ..errors import ArtifactError

KEY = "inputs"
FILES = ("spec", "world", "weights")

_POSIX = os.name == "posix" and {os.open, os.mkdir} <= os.supports_dir_fd
_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
_DIR_FLAGS = os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | getattr(os, "O_NONBLOCK", 0) | _NOFOLLOW
_READ_FLAGS = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | _NOFOLLOW
_NEW_FLAGS = os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW
_HINT = "or set XDG_CACHE_HOME to an absolute folder of your own"

# this process's fallback cache (pid, folder): made by mkdtemp when the home cache is unusable
_fallback: tuple[int, Path] | None = None


class _Unusable(Exception):
    """The home cache cannot be made, or a folder above it could be changed by another
    user: use this process's own temporary folder instead."""


def with_inputs(settings: dict[str, Any]) -> dict[str, Any]:
    """``settings`` with the bytes of its input files (as Latin-1 text: any bytes travel
    through JSON-like serializers unchanged)."""
    inputs = {}
    for key in FILES:
        path = settings.get(key)
        if path:
            data = Path(path).read_bytes()
            inputs[key] = {"name": Path(path).name, "sha256": hashlib.sha256(data).hexdigest(),
                           "bytes": data.decode("latin-1")}
    return {**settings, KEY: inputs}


def cache_dir() -> Path:
    """The folder :func:`resolved` writes into (created and checked now)."""
    fd, path = _open_cache()
    os.close(fd)
    return path


def resolved(settings: dict[str, Any]) -> dict[str, Any]:
    """``settings`` as ``TrainConfig`` takes them: without :data:`KEY`, and, where it was
    there, with the paths of local copies of the files it carried, verified just now."""
    inputs = settings.get(KEY)
    if inputs is None:
        return settings
    out = {k: v for k, v in settings.items() if k != KEY}
    if not _POSIX:   # pragma: no cover - no directory descriptors: this process's folder
        return {**out, **_resolved_here(inputs)}
    root, where = _open_cache()
    try:
        for key, item in inputs.items():
            data = item["bytes"].encode("latin-1")
            sha = hashlib.sha256(data).hexdigest()
            name = Path(item["name"]).name
            if sha != item["sha256"] or name in ("", ".", ".."):
                raise ArtifactError(f"the {key} file {item['name']!r} arrived damaged",
                                    hint="a bug in the transport: report it")
            folder = _sha_dir(sha, root, where / sha)
            try:
                _ensure(folder, name, data, sha, where / sha / name)
            finally:
                os.close(folder)
            out[key] = str(where / sha / name)
    finally:
        os.close(root)
    return out


def _resolved_here(inputs: dict[str, Any]) -> dict[str, str]:  # pragma: no cover
    """Without directory descriptors (not POSIX): copies in a ``mkdtemp`` folder of this
    process, checked by their bytes."""
    global _fallback
    if _fallback is None or _fallback[0] != os.getpid() or not _fallback[1].is_dir():
        _fallback = (os.getpid(), Path(tempfile.mkdtemp(prefix="tltlc-inputs-")))
        atexit.register(_remove, *_fallback)
    out = {}
    for key, item in inputs.items():
        data = item["bytes"].encode("latin-1")
        path = _fallback[1] / hashlib.sha256(data).hexdigest() / Path(item["name"]).name
        if not path.is_file() or path.read_bytes() != data:
            write_atomic(path, data)
        out[key] = str(path)
    return out


def _home_base() -> Path:
    """``$XDG_CACHE_HOME`` (if absolute) or ``~/.cache``, its links resolved: the folders
    above it may be links (``~`` often is one); tltlc's own below it may not."""
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    if os.path.isabs(xdg):
        return Path(os.path.realpath(xdg))
    try:
        return Path(os.path.realpath(Path.home() / ".cache"))
    except RuntimeError:   # no HOME and no password entry
        raise _Unusable from None


def _open_cache() -> tuple[int, Path]:
    """A descriptor of the checked cache folder, and its path (without links)."""
    global _fallback
    try:
        return _open_home_cache()
    except _Unusable:
        pass
    if _fallback is not None and _fallback[0] == os.getpid():
        try:
            return _walk_own(_fallback[1]), _fallback[1]
        except FileNotFoundError:   # removed under us: make another
            pass
    try:
        made = Path(os.path.realpath(tempfile.mkdtemp(prefix="tltlc-inputs-")))
    except OSError as exc:
        raise ArtifactError(f"{tempfile.gettempdir()}: cannot make a private folder for the "
                            f"run's input files ({exc.strerror})",
                            hint="set TMPDIR to a folder you can write") from None
    _fallback = (os.getpid(), made)
    atexit.register(_remove, os.getpid(), made)
    return _walk_own(made), made


def _open_home_cache() -> tuple[int, Path]:
    """The home cache (see the module's text), its missing levels made 0700;
    :class:`_Unusable` if a level cannot be made or a folder above it could be changed by
    another user, an :class:`ArtifactError` if tltlc's own folders are not yours alone."""
    base = _home_base()
    cache = base / "tltlc" / "inputs"
    fd = _walk(base.parent)
    try:
        fd = _step(fd, base.name, lambda parent: _checked_dir(base.name, parent))
        fd = _step(fd, "tltlc", lambda parent: _own_dir("tltlc", parent, cache.parent))
        fd = _step(fd, "inputs", lambda parent: _own_dir("inputs", parent, cache))
        return fd, cache
    except BaseException:
        os.close(fd)
        raise


def _step(parent: int, name: str, open_: Callable[[int], int]) -> int:
    """Make ``name`` in ``parent`` (0700) if missing, open it with ``open_``; close
    ``parent``. :class:`_Unusable` if it cannot be made."""
    try:
        os.mkdir(name, 0o700, dir_fd=parent)
    except FileExistsError:
        pass
    except OSError:
        raise _Unusable from None
    try:
        fd = open_(parent)
    except FileNotFoundError:   # removed as it was made
        raise _Unusable from None
    os.close(parent)
    return fd


def _checked_dir(name: str, parent: int) -> int:
    """``name`` in ``parent`` opened as a folder that no other user can change, else
    :class:`_Unusable`."""
    try:
        fd = os.open(name, _DIR_FLAGS, dir_fd=parent)
    except OSError:
        raise _Unusable from None
    if _can_be_changed(os.fstat(fd)):
        os.close(fd)
        raise _Unusable
    return fd


def _remove(pid: int, folder: Path) -> None:
    if os.getpid() == pid:   # not in a forked child that runs atexit
        shutil.rmtree(folder, ignore_errors=True)


def _walk_own(folder: Path) -> int:
    """A descriptor of ``folder`` (made by mkdtemp), every folder on the way checked."""
    try:
        fd = _walk(folder.parent)
    except _Unusable:
        raise ArtifactError(f"{folder.parent}: another user could change this folder or one "
                            "above it, so tltlc keeps no input files there",
                            hint="set TMPDIR to a folder of your own") from None
    try:
        return _own_dir(folder.name, fd, folder)
    finally:
        os.close(fd)


def _walk(path: Path) -> int:
    """A descriptor of the existing folder ``path`` (absolute, no links), opened one
    folder at a time from ``/`` without following links; :class:`_Unusable` if a part is
    missing or not a folder, or if another user could change one (:func:`_can_be_changed`)."""
    fd = os.open("/", _DIR_FLAGS)
    try:
        for part in path.parts[1:]:
            fd = _step_down(fd, part)
        if _can_be_changed(os.fstat(fd)):
            raise _Unusable
        return fd
    except BaseException:
        os.close(fd)
        raise


def _step_down(fd: int, part: str) -> int:
    if _can_be_changed(os.fstat(fd)):
        raise _Unusable
    try:
        nxt = os.open(part, _DIR_FLAGS, dir_fd=fd)
    except OSError:
        raise _Unusable from None
    os.close(fd)
    return nxt


def _can_be_changed(st: os.stat_result) -> bool:
    """Whether another user could rename or replace entries of this folder."""
    if st.st_uid not in (0, os.getuid()):
        return True
    return bool(st.st_mode & 0o022) and not st.st_mode & stat.S_ISVTX


def _own_dir(name: str, parent: int, shown: Path) -> int:
    """A descriptor of tltlc's existing folder ``name`` in ``parent``: a real folder of
    yours that group and others cannot write, or an :class:`ArtifactError` that names it
    and says what is wrong (``FileNotFoundError`` if it is not there)."""
    try:
        fd = os.open(name, _DIR_FLAGS, dir_fd=parent)
    except FileNotFoundError:
        raise
    except OSError:
        try:
            kind = os.lstat(name, dir_fd=parent).st_mode
        except OSError:
            kind = 0
        what = "a symbolic link" if stat.S_ISLNK(kind) else (
            "a FIFO" if stat.S_ISFIFO(kind) else "not a folder")
        raise ArtifactError(f"{shown}: is {what}, not the private folder tltlc keeps input "
                            "files in", hint=f"remove it ({_HINT})") from None
    st = os.fstat(fd)
    problem = None
    if st.st_uid != os.getuid():
        problem = (f"belongs to another user (uid {st.st_uid}), not to you "
                   f"(uid {os.getuid()})", f"remove it, as its owner or root ({_HINT})")
    elif st.st_mode & 0o022:
        problem = (f"can be written by group or others (mode {stat.S_IMODE(st.st_mode):04o})",
                   f"remove it, or run `chmod go-w {shown}` ({_HINT})")
    if problem is not None:
        os.close(fd)
        raise ArtifactError(f"{shown}: {problem[0]}, so tltlc keeps no input files there",
                            hint=problem[1])
    return fd


def _sha_dir(sha: str, root: int, shown: Path) -> int:
    """The checked folder of one input file's copies in the cache ``root``."""
    try:
        os.mkdir(sha, 0o700, dir_fd=root)
    except FileExistsError:
        pass
    except OSError as exc:
        raise ArtifactError(f"{shown}: cannot create the folder ({exc.strerror})",
                            hint=f"check that you can write {shown.parent}") from None
    try:
        return _own_dir(sha, root, shown)
    except FileNotFoundError:
        raise ArtifactError(f"{shown}: removed while it was being made",
                            hint="do not clear the cache while a training runs") from None


def _ensure(folder: int, name: str, data: bytes, sha: str, shown: Path) -> None:
    """``name`` in ``folder`` holds exactly ``data`` (checked by its SHA-256), rewritten
    atomically (a new file, then a rename) if it did not, and checked again after."""
    if _holds(folder, name, len(data), sha):
        return
    tmp = f".{name}.{secrets.token_hex(6)}.tmp"
    try:
        fd = os.open(tmp, _NEW_FLAGS, 0o600, dir_fd=folder)
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, name, src_dir_fd=folder, dst_dir_fd=folder)
    except OSError as exc:
        try:
            os.unlink(tmp, dir_fd=folder)
        except OSError:
            pass
        raise ArtifactError(f"{shown}: cannot write the copy of the input file "
                            f"({exc.strerror})", hint=f"remove {shown}") from None
    if not _holds(folder, name, len(data), sha):   # pragma: no cover - only we write here
        raise ArtifactError(f"{shown}: changed while it was written",
                            hint=f"remove {shown.parent}")


def _holds(folder: int, name: str, size: int, sha: str) -> bool:
    """Whether ``name`` in ``folder`` is a regular file of yours of ``size`` bytes whose
    SHA-256 is ``sha`` (never following a link, never waiting on a FIFO)."""
    try:
        fd = os.open(name, _READ_FLAGS, dir_fd=folder)
    except OSError:
        return False
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode) or st.st_uid != os.getuid() or st.st_size != size:
            return False
        digest, left = hashlib.sha256(), size + 1
        while left > 0:
            chunk = os.read(fd, min(left, 1 << 20))
            if not chunk:
                break
            digest.update(chunk)
            left -= len(chunk)
        return left == 1 and digest.hexdigest() == sha
    finally:
        os.close(fd)
