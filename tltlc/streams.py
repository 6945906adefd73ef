"""Standard output and standard error that fail in one clear way (docs/cli.md, "Exit codes";
docs/security.md, "Streams").

Python's own streams turn every failure into an exception that escapes wherever it happens:
a closed stdout is ``None`` (an ``AttributeError`` in the first ``print``), a full one
(``> /dev/full``) an ``OSError`` in a flush, and a reader that went away (``| head -1``) a
``BrokenPipeError``, which Click reports as exit code 1 and the interpreter again at exit.
:func:`guarded` replaces the process's ``sys.stdout`` and ``sys.stderr`` for one command by
text streams over :class:`_Raw`, which remembers the first failure and from then on drops
what is written (so nothing fails twice, at exit or in a thread):

- a reader that went away (EPIPE) raises :class:`BrokenPipe`: the command stops quietly,
  exit code 141 (128 + SIGPIPE, what a shell shows for ``yes | head -1``);
- any other failure (ENOSPC, EIO, EBADF for a stream closed at start) raises
  :class:`StreamError`, an ordinary one-line error, exit code 2;
- a descriptor 0, 1 or 2 closed at start is first pointed at ``/dev/null``, so that no file
  tltlc opens (an artifact being written) can take its number and receive what was meant
  for the terminal.

A failure that something swallowed (a progress line from a thread) still decides the exit
code at the end (:meth:`Guard.exit_code`). Streams that are not the process's own (a test
runner's capture) are left alone.
"""

from __future__ import annotations

import errno
import io
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager

from .errors import TltlcError

EXIT_PIPE = 141   # 128 + SIGPIPE (13)
NAMES = {1: "standard output", 2: "standard error"}


class BrokenPipe(Exception):
    """The reader of standard output or standard error went away (EPIPE)."""

    def __init__(self, name: str):
        super().__init__(f"{name}: the reader went away")


class StreamError(TltlcError):
    """Standard output or standard error cannot be written (a full disk, an I/O error, a
    stream closed at start): one line, exit code 2."""

    def __init__(self, name: str, reason: str):
        super().__init__(f"<{name}>: cannot write ({reason})",
                         hint="give tltlc a standard output and error it can write (a file "
                         "on a disk with space, a terminal, or > /dev/null)")
        self.said = False   # written on stderr by a handler


class _Raw(io.RawIOBase):
    """File descriptor ``fd`` for writing; its first failure is kept in :attr:`failed` and
    raised once, later writes are dropped."""

    def __init__(self, fd: int, closed_at_start: bool):
        super().__init__()
        self.fd = fd
        self.name_ = NAMES[fd]
        self.closed_at_start = closed_at_start
        self.failed: BaseException | None = None

    def writable(self) -> bool:
        return True

    def fileno(self) -> int:
        return self.fd

    def isatty(self) -> bool:
        return self.failed is None and os.isatty(self.fd)

    def write(self, b: bytes | bytearray | memoryview) -> int:   # type: ignore[override]
        n = len(memoryview(b))
        if self.failed is not None:
            return n
        if self.closed_at_start:   # nothing reaches the /dev/null behind it
            self.failed = StreamError(self.name_, "it was closed when tltlc started")
            raise self.failed
        try:
            return os.write(self.fd, b)
        except BrokenPipeError:
            self.failed = BrokenPipe(self.name_)
        except OSError as exc:
            self.failed = StreamError(self.name_, exc.strerror or str(exc))
        raise self.failed


def _closed(fd: int) -> bool:
    try:
        os.fstat(fd)
    except OSError:
        return True
    return False


class Guard:
    """The guarded streams of one command (:func:`guarded`)."""

    def __init__(self) -> None:
        self.raws: list[_Raw] = []

    def exit_code(self, code: int) -> int:
        """The command's exit code ``code``, or 141 / 2 where a stream failed (a failure
        decides only an exit that was a success or a usage error; a crash stays 70)."""
        failures = [r.failed for r in self.raws if r.failed is not None]
        if any(isinstance(f, BrokenPipe) for f in failures):
            return EXIT_PIPE if code in (0, 1, 2) else code
        if failures and code in (0, 1):
            return 2
        return code

    def finish(self) -> None:
        """Flush both streams (what fails is recorded, never raised), then say on stderr,
        where it still works, each stream failure that no handler has said (one that
        happened in the last flush, or in a thread)."""
        self._flush()
        for raw in self.raws:
            err = raw.failed
            if isinstance(err, StreamError) and not err.said:
                err.said = True
                try:
                    sys.stderr.write(err.render() + "\n")
                except (BrokenPipe, StreamError, OSError, ValueError):
                    pass
        self._flush()

    def _flush(self) -> None:
        for stream in (sys.stdout, sys.stderr):
            try:
                if stream is not None:
                    stream.flush()
            except (BrokenPipe, StreamError, OSError, ValueError):
                pass


@contextmanager
def guarded() -> Iterator[Guard]:
    """Replace ``sys.stdout`` and ``sys.stderr`` by guarded streams while the block runs
    (only where they are the process's own), then flush and restore them."""
    guard = Guard()
    saved = sys.stdout, sys.stderr
    for fd in (0, 1, 2):   # a closed 0-2 would be taken by the next file opened
        if _closed(fd):
            null = os.open(os.devnull, os.O_RDWR)
            if null != fd:
                os.dup2(null, fd)
                os.close(null)
    for fd, attr, original in ((1, "stdout", sys.__stdout__), (2, "stderr", sys.__stderr__)):
        current = getattr(sys, attr)
        if current is not original:   # a test runner's capture, or a caller's own stream
            continue
        raw = _Raw(fd, current is None)
        guard.raws.append(raw)
        stream = io.TextIOWrapper(
            io.BufferedWriter(raw),   # type: ignore[type-var]
            encoding=getattr(current, "encoding", None) or "utf-8",
            errors=getattr(current, "errors", None) or "strict",
            line_buffering=bool(getattr(current, "line_buffering", False)) or fd == 2)
        setattr(sys, attr, stream)
    try:
        yield guard
    finally:
        guard.finish()
        sys.stdout, sys.stderr = saved
        if any(isinstance(r.failed, BrokenPipe) for r in guard.raws):
            _quiet_exit_streams()


def _quiet_exit_streams() -> None:
    """After a broken pipe, point 1 and 2 at /dev/null so that the interpreter's own final
    flush (of anything still buffered in the original streams) cannot fail again."""
    try:
        null = os.open(os.devnull, os.O_WRONLY)
    except OSError:   # pragma: no cover
        return
    for fd in (1, 2):
        try:
            os.dup2(null, fd)
        except OSError:   # pragma: no cover
            pass
    os.close(null)


def is_stream_failure(exc: BaseException) -> bool:
    """An exception that a failing standard stream raised (:func:`guarded`)."""
    return isinstance(exc, BrokenPipe | StreamError) or (
        isinstance(exc, OSError) and exc.errno == errno.EPIPE)
