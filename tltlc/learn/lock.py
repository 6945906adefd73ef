"""The run folder's lock: ``RUN/train.lock`` (and a sweep's ``OUT/train.lock``), held by one
training or sweep at a time (docs/learning.md, "Run folder"; docs/security.md)."""

from __future__ import annotations

import errno
import os
import time
from pathlib import Path

from ..errors import ArtifactError

LOCK_FILE = "train.lock"


class RunLock:
    """The exclusive right to write a run folder, held by one training (fresh or resumed)
    at a time: ``RUN/train.lock``, locked with ``flock`` and holding the holder's pid.

    The kernel drops the lock when its holder ends, however it ends (SIGKILL included), so
    a lock file left behind is *stale*: the next training takes it over and says so
    (:attr:`took_over`). Where ``flock`` does not exist, the file is created exclusively
    and a stale one is recognized by its pid no longer running."""

    def __init__(self, run_dir: Path):
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / LOCK_FILE
        self.fd: int | None = None
        self.took_over: int | None = None   # the pid of a stale lock taken over

    def acquire(self) -> RunLock:
        try:
            self.run_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ArtifactError(f"{self.run_dir}: cannot create the run folder "
                                f"({exc.strerror})",
                                hint="choose an output folder that is not a file") from None
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not on POSIX
            return self._acquire_exclusive()
        for _ in range(10):
            fd = self._open(os.O_RDWR | os.O_CREAT)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                os.close(fd)
                if exc.errno not in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EACCES):
                    raise ArtifactError(f"{self.path}: cannot lock ({exc.strerror})") from None
                raise self._held(self._holder(wait=True)) from None
            try:   # the file we locked must still be the one at the path (see release)
                same = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except FileNotFoundError:
                same = False
            if same:
                self.fd = fd
                _HELD.add(fd)
                self._claim(fd)
                return self
            os.close(fd)
        raise self._held(None)  # pragma: no cover - ten lost races in a row

    def _open(self, flags: int) -> int:
        try:
            return os.open(self.path, flags | getattr(os, "O_CLOEXEC", 0), 0o644)
        except OSError as exc:
            raise ArtifactError(f"{self.path}: cannot create the lock ({exc.strerror})",
                                hint="choose an output folder you can write") from None

    def _claim(self, fd: int) -> None:
        """Write our pid into the locked file; remember a stale holder's."""
        old = _pid_of(os.read(fd, 64))
        if old is not None and old != os.getpid():
            self.took_over = old
        os.lseek(fd, 0, os.SEEK_SET)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        os.fsync(fd)

    def _holder(self, wait: bool = False) -> int | None:
        for _ in range(20 if wait else 1):  # the holder writes its pid just after locking
            try:
                pid = _pid_of(self.path.read_bytes())
            except OSError:
                pid = None
            if pid is not None or not wait:
                return pid
            time.sleep(0.01)
        return None

    def _held(self, pid: int | None) -> ArtifactError:
        who = f"pid {pid}" if pid is not None else "another process"
        return ArtifactError(f"{self.run_dir}: another training ({who}) is writing this run "
                             "folder", hint="wait until it ends, or choose another output "
                             "folder; two trainings never share one")

    def _acquire_exclusive(self) -> RunLock:  # pragma: no cover - not on POSIX
        for _ in range(10):
            try:
                fd = self._open(os.O_RDWR | os.O_CREAT | os.O_EXCL)
            except ArtifactError:
                if not self.path.exists():
                    raise
                pid = self._holder(wait=True)
                if pid is not None and _alive(pid):
                    raise self._held(pid) from None
                try:
                    self.path.unlink()
                except FileNotFoundError:
                    pass
                self.took_over = pid
                continue
            self.fd = fd
            _HELD.add(fd)
            os.write(fd, f"{os.getpid()}\n".encode())
            return self
        raise self._held(None)

    def release(self) -> None:
        """Remove the lock file, then unlock (a training that opened the file meanwhile sees,
        once it holds the lock, that the path no longer names its file, and tries again)."""
        if self.fd is None:
            return
        fd, self.fd = self.fd, None
        _HELD.discard(fd)
        try:
            self.path.unlink()
        except OSError:
            pass
        try:
            import fcntl

            fcntl.flock(fd, fcntl.LOCK_UN)
        except (ImportError, OSError):  # pragma: no cover - not on POSIX
            pass
        os.close(fd)

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


_HELD: set[int] = set()   # the file descriptors of the locks this process holds


def close_inherited_locks() -> None:
    """In a forked child: close the copies of the parent's lock files, so that a lock lives
    exactly as long as the training that took it (worker processes call this first)."""
    for fd in list(_HELD):
        try:
            os.close(fd)
        except OSError:
            pass
    _HELD.clear()


def _pid_of(data: bytes) -> int | None:
    text = data.decode("ascii", errors="replace").strip()
    return int(text) if text.isdigit() else None


def _alive(pid: int) -> bool:  # pragma: no cover - not on POSIX
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True
