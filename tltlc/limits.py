"""The bounds on what tltlc reads (docs/security.md, "Bounds on hostile input").

Every reader of an input file or artifact goes through these: a file is read only if it is
a regular file, and at most :data:`MAX_INPUT_BYTES` of it; JSON and YAML may nest at most
:data:`MAX_DEPTH` levels; YAML aliases may rebuild at most :data:`YAML_ALIAS_BUDGET` values;
an npz member is read only after its header (dtype and shape) was checked, and never when it
unpacks to more than :data:`MAX_NPZ_MEMBER_BYTES` (or what the run's configuration allows).

A refusal is a :class:`Refused`, whose reason each reader turns into its own error class
(``WorldError``, ``ArtifactError``, ...) naming the file.
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path
from typing import Any

MAX_INPUT_BYTES = 16 * 1024 * 1024
"""Spec, world, weights, ``train.yaml`` and JSON artifacts: at most 16 MiB each."""

MAX_DEPTH = 64
"""Nesting of lists and mappings in a JSON or YAML file."""

YAML_ALIAS_BUDGET = 10_000
"""Values a YAML file may rebuild through aliases (``*name``), all aliases together."""

MAX_NPZ_MEMBER_BYTES = 1024 * 1024 * 1024
"""The most one array of an npz artifact may unpack to, where the run's configuration does
not say its shape (1 GiB)."""

NPZ_HEADER_BYTES = 16 * 1024
"""Slack per npz member beyond its array's data: the ``.npy`` header."""

MAX_FORMULA_NODES = 100_000
"""Operators and atoms of a spec's formula once its definitions are expanded (a definition
is copied at each use: 30 lines that each use the previous one twice would make 2^30)."""

MAX_ECHO = 200
"""Characters of an input line (or value) that an error message shows."""

MAX_SWEEP_RUNS = 10_000
"""Runs (tasks x configurations) a sweep file may ask for without ``tltlc sweep
--max-runs``: counted from the lengths of its lists before a grid is expanded (12 keys of 10
values would be 10^12 configurations)."""


class Refused(Exception):
    """An input the bounds refuse; ``reason`` completes ``cannot read FILE (...)``."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


def size_text(n: float, places: int | None = None) -> str:
    """``n`` bytes in the largest binary unit: exactly (``16 MiB``, else ``n bytes``) or,
    with ``places``, rounded (``43.4 GiB``: the preflight's estimates)."""
    units = (("TiB", 1 << 40), ("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10))
    if places is not None and n > 1 << 60:   # an estimate of 3000 agents: no float holds it
        return "1 EiB or more"
    for unit, size in units:
        if places is not None and n >= size:
            return f"{n / size:.{places}f} {unit}"
        if places is None and n >= size and n % size == 0:
            return f"{int(n) // size} {unit}"
    return f"{int(n)} bytes"


def count_text(n: int, limit: int = 10**15) -> str:
    """A count for a message: ``n`` itself up to ``limit``, else its order of magnitude,
    ``~10^K`` (a product over 3000 agents has thousands of digits: ``str`` refuses more than
    4300, and no message should hold them)."""
    if n <= limit:
        return str(n)
    return f"~10^{int((n.bit_length() - 1) * 0.30102999566)}"


def file_kind(mode: int) -> str:
    """What a file of ``st_mode`` ``mode`` is, in words: ``a folder``, ``a named pipe
    (FIFO)``, ``a character device``, ... (for messages that refuse it)."""
    kinds = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a named pipe (FIFO)"),
             (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
             (stat.S_ISSOCK, "a socket"), (stat.S_ISLNK, "a symbolic link"),
             (stat.S_ISREG, "a regular file"))
    return next((text for test, text in kinds if test(mode)), "not a regular file")


def check_regular(path: str | Path) -> os.stat_result:
    """``os.stat(path)``, refusing anything but a regular file (a FIFO, a device such as
    ``/dev/zero``, a folder): such a file may never end, or block forever."""
    st = os.stat(path)
    if not stat.S_ISREG(st.st_mode):
        kind = ("a folder" if stat.S_ISDIR(st.st_mode)
                else "a named pipe (FIFO)" if stat.S_ISFIFO(st.st_mode)
                else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode)
                else "not a regular file")
        raise Refused(f"it is {kind}, not a regular file")
    return st


def read_limited(path: str | Path, max_bytes: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of the regular file ``path``, refusing more than ``max_bytes``.

    The file is opened without blocking (a FIFO swapped in after the check does not hang)
    and checked again once open. ``OSError`` (no such file, permissions) passes through."""
    check_regular(path)
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise Refused("it is not a regular file")
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        chunks: list[bytes] = []
        left = max_bytes + 1
        while left > 0:
            chunk = os.read(fd, min(left, 1 << 20))
            if not chunk:
                break
            chunks.append(chunk)
            left -= len(chunk)
    finally:
        os.close(fd)
    data = b"".join(chunks)
    if len(data) > max_bytes:
        raise Refused(f"it is larger than the limit of {size_text(max_bytes)}")
    return data


def text_limited(text: str, max_bytes: int = MAX_INPUT_BYTES) -> str:
    """``text`` (standard input already read), refused above ``max_bytes`` characters."""
    if len(text) > max_bytes:
        raise Refused(f"it is larger than the limit of {size_text(max_bytes)}")
    return text


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def json_depth(obj: Any) -> int:
    """How deeply lists and mappings nest in ``obj`` (0 for a scalar), without recursion."""
    deepest = 0
    stack: list[tuple[Any, int]] = [(obj, 0)]
    while stack:
        x, d = stack.pop()
        if isinstance(x, dict):
            x = list(x.values())
        if isinstance(x, list):
            d += 1
            deepest = max(deepest, d)
            if d > MAX_DEPTH:
                break
            stack.extend((c, d) for c in x if isinstance(c, (list, dict)))
    return deepest


def json_loads(data: bytes | str) -> Any:
    """Strict JSON: UTF-8, no NaN or Infinity, at most :data:`MAX_DEPTH` levels deep.
    Raises :class:`Refused` with the reason (never ``RecursionError``)."""
    try:
        text = data.decode("utf-8") if isinstance(data, bytes) else data
    except UnicodeDecodeError as exc:
        raise Refused(f"not UTF-8 at byte {exc.start}") from None
    try:
        obj = json.loads(text, parse_constant=_no_constant)
    except RecursionError:
        raise Refused(f"nested more than {MAX_DEPTH} levels deep") from None
    except json.JSONDecodeError as exc:
        raise Refused(f"invalid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") \
            from None
    except ValueError as exc:  # NaN, or an integer of more than 4300 digits
        raise Refused(f"invalid JSON: {clip(str(exc))}") from None
    if json_depth(obj) > MAX_DEPTH:
        raise Refused(f"nested more than {MAX_DEPTH} levels deep")
    return obj


def clip(text: str, limit: int = MAX_ECHO) -> str:
    """``text``, its middle elided when it is longer than ``limit`` characters."""
    if len(text) <= limit:
        return text
    half = limit // 2
    return f"{text[:half]}...({len(text) - 2 * half} characters)...{text[-half:]}"
