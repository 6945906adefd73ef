"""The run folder's lock: ``RUN/train.lock`` (and a sweep's ``OUT/train.lock``), held by one
training or sweep at a time (docs/learning.md, "Run folder"; docs/security.md)."""

from __future__ import annotations

import errno
import os
import stat
import time
from pathlib import Path

from ..artifacts import remove_stale_temporaries
from ..errors import ArtifactError
from ..limits import file_kind

LOCK_FILE = "train.lock"


class RunLock:
    """The exclusive right to write a run folder, held by one training (fresh or resumed)
    at a time: ``RUN/train.lock``, locked with ``flock`` and holding the holder's pid.

    The kernel drops the lock when its holder ends, however it ends (SIGKILL included), so
    a lock file left behind is *stale*: the next training takes it over and says so
    (:attr:`took_over`), but only when the pid it names provably no longer runs (a pid
    that runs, pid 1 among them, is a planted or foreign file: refused, with a hint to
    remove it). Where ``flock`` does not exist, the file is created exclusively and a stale
    one is recognized by its pid no longer running.

    The file is opened without following a link and without blocking (``O_NOFOLLOW``,
    ``O_NONBLOCK``), and anything but a plain regular file with one name (a symbolic link,
    a FIFO, a device, a folder, a hard link to another file) is refused before a byte of it
    is read or written; it is never truncated before ``flock`` succeeds (docs/security.md,
    "Locks")."""

    def __init__(self, run_dir: Path):
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / LOCK_FILE
        self.fd: int | None = None
        self.took_over: int | None = None   # the pid of a stale lock taken over
        self.removed: list[Path] = []       # temporary files of killed writes, removed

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
                try:
                    self._claim(fd)
                except BaseException:
                    fcntl.flock(fd, fcntl.LOCK_UN)
                    os.close(fd)
                    raise
                self.fd = fd
                _HELD.add(fd)
                # what a killed write left (a SIGKILL during a checkpoint): ours to remove now
                self.removed = remove_stale_temporaries(self.run_dir)
                return self
            os.close(fd)
        raise self._held(None)  # pragma: no cover - ten lost races in a row

    def _open(self, flags: int) -> int:
        """The lock file, opened without following a link or blocking, and checked to be a
        regular file with one name (:func:`_refuse_odd`) before anything reads it."""
        _refuse_odd(self.path, _lstat(self.path))   # before open: a device is never opened
        try:
            fd = os.open(self.path, flags | _NOFOLLOW | getattr(os, "O_CLOEXEC", 0), 0o644)
        except OSError as exc:
            if exc.errno == errno.ELOOP:   # a link planted between the check and the open
                raise _odd(self.path, "a symbolic link") from None
            raise ArtifactError(f"{self.path}: cannot create the lock ({exc.strerror})",
                                hint="choose an output folder you can write") from None
        try:
            _refuse_odd(self.path, os.fstat(fd))
        except BaseException:
            os.close(fd)
            raise
        return fd

    def _claim(self, fd: int) -> None:
        """Write our pid into the locked file; take over a stale holder's only when that pid
        provably no longer runs (:func:`_gone`)."""
        try:
            old = _pid_of(os.read(fd, 64))
            if old is not None and old != os.getpid():
                if not _gone(old):
                    raise ArtifactError(
                        f"{self.path}: names pid {old}, which is running but does not hold "
                        "the lock (a lock file of another program, or planted)",
                        hint=f"if no training writes {self.run_dir}, remove {self.path} and "
                        "try again")
                self.took_over = old
            os.lseek(fd, 0, os.SEEK_SET)
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            os.fsync(fd)
        except OSError as exc:   # a full disk, an I/O error
            raise ArtifactError(f"{self.path}: cannot write the lock ({exc.strerror})",
                                hint="free space on that disk, or choose another output "
                                "folder") from None

    def _holder(self, wait: bool = False) -> int | None:
        for _ in range(20 if wait else 1):  # the holder writes its pid just after locking
            pid = None
            try:
                fd = os.open(self.path, os.O_RDONLY | _NOFOLLOW | os.O_NONBLOCK)
                try:
                    if _plain(os.fstat(fd)):
                        pid = _pid_of(os.read(fd, 64))
                finally:
                    os.close(fd)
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
                if pid is not None and not _gone(pid):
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


def _gone(pid: int) -> bool:
    """True only when no process has the id ``pid`` (``kill(pid, 0)`` says ESRCH); pid 0
    and 1 never are (init always runs, and 0 is not a process), and a process of another
    user (EPERM) runs."""
    if pid <= 1:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except OSError:
        return False
    return False


_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)


def _lstat(path: Path) -> os.stat_result | None:
    try:
        return os.lstat(path)
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise ArtifactError(f"{path}: cannot use the lock ({exc.strerror})",
                            hint="choose an output folder you can write") from None


def _plain(st: os.stat_result) -> bool:
    return stat.S_ISREG(st.st_mode) and st.st_nlink == 1


def _refuse_odd(path: Path, st: os.stat_result | None) -> None:
    """Refuse a lock path that holds anything but a regular file with one name."""
    if st is None or _plain(st):
        return
    if stat.S_ISREG(st.st_mode):
        raise _odd(path, f"a regular file with {st.st_nlink} names (hard links)")
    raise _odd(path, file_kind(st.st_mode))


def _odd(path: Path, what: str) -> ArtifactError:
    return ArtifactError(f"{path}: is {what}, not a lock file tltlc made; nothing was "
                         "read or written through it",
                         hint=f"remove {path} (if no training writes the folder) and try "
                         "again")
