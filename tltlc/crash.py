"""The last resort of the command line: an unexpected exception becomes one line and a crash
report, never a raw traceback (docs/cli.md, "Exit codes").

:class:`~tltlc.errors.TltlcError` is the user's mistake and has its own message and exit code;
anything else that escapes a command is tltlc's bug. :func:`report_crash` writes the
traceback to a crash report, prints one line that names the command, the version and the
report, and returns exit code 70 (``EX_SOFTWARE``). ``tltlc --debug CMD`` or
``TLTLC_DEBUG=1`` also prints the traceback. Ctrl-C is not a crash (exit code 130).
"""

from __future__ import annotations

import os
import platform
import shlex
import sys
import tempfile
import time
import traceback
from collections.abc import Sequence
from pathlib import Path

from . import __version__

EXIT_INTERNAL = 70          # EX_SOFTWARE (sysexits.h): an internal software error
DEBUG_ENV = "TLTLC_DEBUG"


def debug_wanted(flag: bool = False) -> bool:
    """``--debug`` given, or ``TLTLC_DEBUG`` set to anything but ``""``, ``0``, ``false``."""
    return flag or os.environ.get(DEBUG_ENV, "").strip().lower() not in ("", "0", "false",
                                                                          "no")


def crash_dirs() -> list[Path]:
    """Where crash reports go, in order of preference: ``$XDG_STATE_HOME/tltlc``
    (``~/.local/state/tltlc`` without it), else the temporary folder's ``tltlc-crashes``."""
    state = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return [Path(state) / "tltlc", Path(tempfile.gettempdir()) / "tltlc-crashes"]


def write_crash_report(command: str, exc: BaseException) -> Path | None:
    """A new file with the command, the versions and the traceback; None if no folder of
    :func:`crash_dirs` takes it."""
    stamp = time.strftime("%Y%m%dT%H%M%S")
    lines = [f"tltlc {__version__} crash report",
             f"time: {time.strftime('%Y-%m-%d %H:%M:%S %z')}",
             f"command: {command}",
             f"python: {platform.python_version()} ({sys.executable})",
             f"platform: {platform.platform()}"]
    numpy = sys.modules.get("numpy")
    if numpy is not None:
        lines.append(f"numpy: {getattr(numpy, '__version__', '?')}")
    text = "\n".join(lines) + "\n\n" + "".join(traceback.format_exception(exc))
    for folder in crash_dirs():
        try:
            folder.mkdir(parents=True, exist_ok=True)
            for k in range(100):
                path = folder / f"crash-{stamp}-{os.getpid()}{f'-{k}' if k else ''}.txt"
                try:
                    with open(path, "x", encoding="utf-8") as fh:
                        fh.write(text)
                    return path
                except FileExistsError:
                    continue
        except OSError:
            continue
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
    if debug_wanted(debug):
        sys.stderr.write("".join(traceback.format_exception(exc)))
    report = (f"the crash report {path}" if path is not None
              else "this line (no crash report could be written)")
    sys.stderr.write(f"tltlc: internal error ({one_line(exc)}) in `{command}`, tltlc "
                     f"{__version__}; please report it with {report}; --debug or "
                     f"{DEBUG_ENV}=1 shows the traceback\n")
    return EXIT_INTERNAL
