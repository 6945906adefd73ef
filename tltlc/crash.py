"""The last resort of the command line: an unexpected exception becomes one line and a crash
report, never a raw traceback (docs/cli.md, "Exit codes").

:class:`~tltlc.errors.TltlcError` is the user's mistake and has its own message and exit code;
anything else that escapes a command is tltlc's bug. :func:`report_crash` writes the
traceback to a crash report, prints one line that names the command, the version and the
report, and returns exit code 70 (``EX_SOFTWARE``). ``tltlc --debug CMD`` or
``TLTLC_DEBUG=1`` (also ``true`` or ``yes``; anything else is off) also prints the
traceback. Ctrl-C is not a crash (exit code 130).

The report names your command line, so it is yours alone (docs/security.md, "Crash
reports"): it is created new (``O_EXCL``, never through a symbolic link) with mode 0600 in
``$XDG_STATE_HOME/tltlc`` (``XDG_STATE_HOME`` only when it is an absolute path, else
``~/.local/state/tltlc``), a folder of mode 0700 that must be your own (an existing one is
tightened to 0700; a symbolic link, or a folder of another user, is not used). There is no
fallback in the shared temporary folder, where another user could create the folder first:
without a usable folder the line says that no report could be written. The command line is
cut to :data:`MAX_REPORT_COMMAND` characters in the report and :data:`MAX_LINE_COMMAND` in
the line.
"""

from __future__ import annotations

import os
import platform
import shlex
import stat
import sys
import time
import traceback
from collections.abc import Sequence
from pathlib import Path

from . import __version__
from .limits import clip

EXIT_INTERNAL = 70          # EX_SOFTWARE (sysexits.h): an internal software error
DEBUG_ENV = "TLTLC_DEBUG"
DEBUG_ON = ("1", "true", "yes")
MAX_REPORT_COMMAND = 2000   # characters of the command line in the report
MAX_LINE_COMMAND = 200      # ... and in the one line on stderr
MAX_REPORT_LINE = 2000      # characters of any one line of the report's traceback


def debug_wanted(flag: bool = False) -> bool:
    """``--debug`` given, or ``TLTLC_DEBUG`` set to ``1``, ``true`` or ``yes`` (any case):
    ``off``, ``0`` or a typo never turn tracebacks on."""
    return flag or os.environ.get(DEBUG_ENV, "").strip().lower() in DEBUG_ON


def crash_dirs() -> list[Path]:
    """Where crash reports go: ``$XDG_STATE_HOME/tltlc`` where ``XDG_STATE_HOME`` is an
    absolute path (the XDG spec ignores a relative one), else ``~/.local/state/tltlc``.
    No shared temporary folder: another user could have created it first."""
    state = os.environ.get("XDG_STATE_HOME", "")
    if os.path.isabs(state):
        return [Path(state) / "tltlc"]
    try:
        return [Path.home() / ".local" / "state" / "tltlc"]
    except RuntimeError:            # no HOME and no password entry: no report
        return []


def _private_folder(folder: Path) -> int:
    """An open descriptor of ``folder``, created with mode 0700 if missing. It must be a
    folder (not a symbolic link) of this user; group and others lose their access to it.
    ``OSError`` if it cannot be used."""
    folder.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.mkdir(folder, 0o700)
    except FileExistsError:
        pass
    flags = os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | getattr(os, "O_NOFOLLOW", 0) | \
        getattr(os, "O_CLOEXEC", 0)
    fd = os.open(folder, flags)       # a symbolic link: ELOOP (O_NOFOLLOW)
    try:
        st = os.fstat(fd)
        if not stat.S_ISDIR(st.st_mode) or (hasattr(os, "geteuid")
                                            and st.st_uid != os.geteuid()):
            raise PermissionError(f"{folder}: not a folder of this user")
        if st.st_mode & 0o077:
            os.fchmod(fd, 0o700)
    except BaseException:
        os.close(fd)
        raise
    return fd


def _report_text(command: str, exc: BaseException) -> str:
    lines = [f"tltlc {__version__} crash report",
             f"time: {time.strftime('%Y-%m-%d %H:%M:%S %z')}",
             f"command: {clip(command, MAX_REPORT_COMMAND)}",
             f"python: {platform.python_version()} ({sys.executable})",
             f"platform: {platform.platform()}"]
    numpy = sys.modules.get("numpy")
    if numpy is not None:
        lines.append(f"numpy: {getattr(numpy, '__version__', '?')}")
    trace = "".join(traceback.format_exception(exc)).splitlines()
    return "\n".join(lines) + "\n\n" + "\n".join(clip(t, MAX_REPORT_LINE) for t in trace) + "\n"


def write_crash_report(command: str, exc: BaseException) -> Path | None:
    """A new file (mode 0600) with the command, the versions and the traceback; None if no
    folder of :func:`crash_dirs` takes it."""
    stamp = time.strftime("%Y%m%dT%H%M%S")
    text = _report_text(command, exc)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | \
        getattr(os, "O_CLOEXEC", 0)
    for folder in crash_dirs():
        try:
            dir_fd = _private_folder(folder)
        except OSError:
            continue
        try:
            for k in range(100):
                name = f"crash-{stamp}-{os.getpid()}{f'-{k}' if k else ''}.txt"
                try:
                    fd = os.open(name, flags, 0o600, dir_fd=dir_fd)
                except FileExistsError:
                    continue
                # a command line of undecodable bytes (surrogates) is written escaped
                with os.fdopen(fd, "w", encoding="utf-8", errors="backslashreplace") as fh:
                    fh.write(text)
                return folder / name
        except OSError:
            continue
        finally:
            os.close(dir_fd)
    return None


def one_line(exc: BaseException, limit: int = 160) -> str:
    """``Type: message`` on one line, shortened to ``limit`` characters."""
    msg = " ".join(str(exc).split())
    text = f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."


def report_crash(exc: BaseException, argv: Sequence[str], *, debug: bool = False) -> int:
    """Report an unexpected exception of ``tltlc ARGV`` on stderr; returns the exit code."""
    command = shlex.join(["tltlc", *argv])
    path = write_crash_report(command, exc)
    shown = clip(command, MAX_LINE_COMMAND)
    if debug_wanted(debug):
        sys.stderr.write("".join(traceback.format_exception(exc)))
    report = (f"the crash report {path}" if path is not None
              else "this line (no crash report could be written)")
    sys.stderr.write(f"tltlc: internal error ({one_line(exc)}) in `{shown}`, tltlc "
                     f"{__version__}; please report it with {report}; --debug or "
                     f"{DEBUG_ENV}=1 shows the traceback\n")
    return EXIT_INTERNAL
