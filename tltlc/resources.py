"""Memory preflight shared by every command (docs/learning.md, "Resource preflight").

The memory this process may still allocate (Linux: ``MemAvailable`` of ``/proc/meminfo``,
the cgroup's ``memory.max`` and ``RLIMIT_AS``, the least of those that are set) or the
user's ``--max-memory``; an estimate made of :class:`Part` s is refused with one
:class:`ResourceError` that names the setting to change, the estimate, the limit and the
largest part.

``train`` and ``evaluate`` estimate their arrays from their settings
(:mod:`tltlc.learn.preflight`). ``plan``, ``check`` and ``compile`` run searches whose size
only their bound (``--max-states``) and the inputs tell: the command opens a
:func:`memory_budget`, and the world search (:mod:`tltlc.product.search`) and the automaton
construction (:mod:`tltlc.automata.progression`) check against :func:`budget` before they
start (from ``--max-states``) and again as they grow (from what they hold so far and what
the next step will allocate). Without an open budget (library calls, training) nothing is
checked.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from pathlib import Path

from .errors import TltlcError
from .limits import size_text

UNITS = {"": 1, "b": 1, "k": 1 << 10, "kb": 1 << 10, "kib": 1 << 10, "m": 1 << 20,
         "mb": 1 << 20, "mib": 1 << 20, "g": 1 << 30, "gb": 1 << 30, "gib": 1 << 30,
         "t": 1 << 40, "tb": 1 << 40, "tib": 1 << 40}
BASE_BYTES = 200 << 20
"""What any call holds before its arrays: the interpreter, numpy, the task (about 200 MiB)."""

DOC = 'docs/learning.md, "Resource preflight"'


class ResourceError(TltlcError):
    """A run whose estimated memory exceeds what is available (or ``--max-memory``)."""


@dataclass(frozen=True)
class Part:
    what: str          # e.g. "PPO's batch traces"
    bytes: int
    factors: str       # e.g. "horizon 50 x seeds 100000 x ppo_batch 8 x ..."
    change: str        # the settings to lower, e.g. "--seeds, ppo_batch or the horizon"
    field: str         # the one the message starts with: the largest factor


def parse_size(text: str) -> int:
    """``4G``, ``512M``, ``2GiB``, ``1000000`` (bytes) -> bytes; a :class:`ResourceError`
    for anything else."""
    m = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*([A-Za-z]*)\s*", text)
    unit = m.group(2).lower() if m else ""
    if m is None or unit not in UNITS or float(m.group(1)) <= 0:
        raise ResourceError(f"--max-memory: cannot read {text[:40]!r} as a size",
                            hint="write a size such as 4G, 512M or 2GiB (K, M, G, T: "
                            "powers of 1024)")
    return int(float(m.group(1)) * UNITS[unit])


def size(n: float) -> str:
    return size_text(n, places=1)


def _read_int(path: str, pattern: str | None = None) -> int | None:
    try:
        text = Path(path).read_text(encoding="ascii", errors="replace")
    except OSError:
        return None
    if pattern is not None:
        m = re.search(pattern, text, re.MULTILINE)
        if m is None:
            return None
        text = m.group(1)
    try:
        return int(text.strip())
    except ValueError:   # "max": no cgroup limit
        return None


def available_memory() -> tuple[int, str] | None:
    """The memory this process may still allocate and where that figure comes from, or
    None where it cannot be told (not Linux)."""
    found: list[tuple[int, str]] = []
    kib = _read_int("/proc/meminfo", r"^MemAvailable:\s*(\d+)\s*kB")
    if kib is not None:
        found.append((kib * 1024, "MemAvailable in /proc/meminfo"))
    limit = _read_int("/sys/fs/cgroup/memory.max")
    if limit is not None:
        used = _read_int("/sys/fs/cgroup/memory.current") or 0
        found.append((max(0, limit - used), "the cgroup's memory.max"))
    try:
        import resource

        soft = resource.getrlimit(resource.RLIMIT_AS)[0]
        if soft != resource.RLIM_INFINITY and soft > 0:
            found.append((soft, "the address-space limit (ulimit -v)"))
    except (ImportError, OSError, ValueError):   # pragma: no cover - not POSIX
        pass
    return min(found) if found else None


def resolve_limit(max_memory: str | int | None) -> tuple[int, str] | None:
    """``--max-memory`` in bytes where given, else :func:`available_memory`."""
    if max_memory is None:
        return available_memory()
    n = max_memory if isinstance(max_memory, int) else parse_size(max_memory)
    return n, "--max-memory"


def refuse(task: str, parts: list[Part], limit: tuple[int, str] | None,
           doc: str = DOC) -> None:
    """Raise :class:`ResourceError` when ``BASE_BYTES`` plus the parts exceed ``limit``."""
    total = BASE_BYTES + sum(p.bytes for p in parts)
    if limit is None or total <= limit[0]:
        return
    big = max(parts, key=lambda p: p.bytes)
    raise ResourceError(
        f"{big.field}: {task} needs about {size(total)} of memory, more than the "
        f"{size(limit[0])} available ({limit[1]}); the largest part is {big.what}, "
        f"{size(big.bytes)} ({big.factors})",
        hint=f"lower {big.change}, or set a higher --max-memory ({doc})")


@dataclass(frozen=True)
class Budget:
    """The limit a command's searches check against (:func:`memory_budget`)."""

    limit: tuple[int, str]
    automaton: bool = False   # the command's --max-states bounds the automaton (compile)

    def check(self, task: str, parts: list[Part]) -> None:
        refuse(task, parts, self.limit)


_BUDGET: ContextVar[Budget | None] = ContextVar("tltlc_memory_budget", default=None)


def budget() -> Budget | None:
    """The budget of the command running now, or None (no check)."""
    return _BUDGET.get()


@contextmanager
def memory_budget(max_memory: str | int | None, *, automaton: bool = False
                  ) -> Iterator[Budget | None]:
    """Check the searches run inside against ``--max-memory`` (or, without it, the memory
    available now); a bad size is refused here, before any work. ``automaton``: the
    command's ``--max-states`` bounds the automaton construction (``compile``), which is
    then also checked up front."""
    limit = resolve_limit(max_memory)
    token = _BUDGET.set(None if limit is None else Budget(limit, automaton))
    try:
        yield _BUDGET.get()
    finally:
        _BUDGET.reset(token)
