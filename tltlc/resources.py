"""Memory preflight shared by every command (docs/learning.md, "Resource preflight").

An estimate is what this process holds now (its resident size, ``VmRSS``; where that cannot
be read, :data:`BASE_BYTES`) plus the :class:`Part` s it is about to allocate. It is decided
against two kinds of limit (:func:`memory_limits`):

- the **hard** limits of this process, which no other process changes: ``--max-memory``
  where given, else the machine's memory (``MemTotal + SwapTotal``); the ``memory.max`` of
  the process's cgroup (v2; v1: ``memory.limit_in_bytes``); and the address-space limit
  (``RLIMIT_AS``, ``ulimit -v``), which bounds the virtual size and so is compared against
  the size mapped now (``VmSize``) plus the parts. Over one: one :class:`ResourceError` that
  names the setting to change, the estimate, the limit and the largest part.
- the **soft** ones, what other processes leave free now (``MemAvailable`` of
  ``/proc/meminfo`` plus what this process holds; in a cgroup, its ``memory.max`` less the
  others' use), only without ``--max-memory``: over one, a :class:`MemoryWarning` (one line
  on stderr: ``warning: ...; going on``) and the command goes on.

``train`` and ``evaluate`` estimate their arrays from their settings
(:mod:`tltlc.learn.preflight`). ``plan``, ``check`` and ``compile`` run searches whose size
only the inputs tell: the command opens a :func:`memory_budget`, and the world search
(:mod:`tltlc.product.search`) and the automaton construction
(:mod:`tltlc.automata.progression`) check against :func:`budget` before they start (what
they allocate at once) and again as they grow (before each level, from what the next step
will allocate). Without an open budget (library calls, training) a search that goes through
:func:`search_memory` (the world energy's, the planner's) checks against the process's hard
limits alone, and its refusal is a :class:`SearchMemoryError`, which the callers that can do
without the search's result turn into a fallback (docs/performance.md, "Memory: every world
search behind the preflight"). :func:`recorded_estimates` collects the estimates decided
(benchmarks/preflight.py).
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from pathlib import Path

from .errors import PlanError, TltlcError
from .limits import size_text

UNITS = {"": 1, "b": 1, "k": 1 << 10, "kb": 1 << 10, "kib": 1 << 10, "m": 1 << 20,
         "mb": 1 << 20, "mib": 1 << 20, "g": 1 << 30, "gb": 1 << 30, "gib": 1 << 30,
         "t": 1 << 40, "tb": 1 << 40, "tib": 1 << 40}
BASE_BYTES = 64 << 20
"""What a call holds before its arrays where its resident size cannot be read (not Linux):
the interpreter, numpy and the task, about 64 MiB (measured: 44-130 MiB, docs/performance.md,
"Memory preflight")."""

NO_CGROUP_LIMIT = 1 << 60
"""A cgroup v1 ``memory.limit_in_bytes`` at or above this means no limit (its "max" is
2^63 rounded down to a page)."""

DOC = 'docs/learning.md, "Resource preflight"'


class ResourceError(TltlcError):
    """A run whose estimated memory exceeds a hard limit of this process (``--max-memory``,
    the machine's memory, the cgroup's, ``ulimit -v``)."""


class SearchMemoryError(ResourceError, PlanError):
    """A world search refused for its memory (up front, or as it grows): a
    :class:`ResourceError` (exit code 2, the limit named) that is also a
    :class:`~tltlc.errors.PlanError`, a search that cannot be done, so that the callers that
    can go on without its result (the training's world energy, ``evaluate``'s optimum,
    ``check``'s world checks, ``compile``'s ``energy.world.json``) fall back as they do for a
    search past ``--max-states``."""


class MemoryWarning(UserWarning):
    """A run whose estimated memory exceeds only what other processes leave free now
    (``MemAvailable``; a cgroup's other processes): the command goes on (the command line
    shows it as one line on stderr)."""


@dataclass(frozen=True)
class Part:
    what: str          # e.g. "PPO's batch traces"
    bytes: int
    factors: str       # e.g. "horizon 50 x seeds 100000 x ppo_batch 8 x ..."
    change: str        # the settings to lower, e.g. "--seeds, ppo_batch or the horizon"
    field: str         # the one the message starts with: the largest factor
    held: bool = False  # allocated already: in the resident size, where that is read


@dataclass(frozen=True)
class Limit:
    """One limit an estimate is decided against (:func:`memory_limits`)."""

    bytes: int
    source: str          # where it comes from, shown in parentheses
    hard: bool           # this process cannot exceed it: refuse; else warn and go on
    address_space: bool = False   # RLIMIT_AS: compared with the mapped size plus the parts
    raise_it: str | None = None   # how to raise it, for the hint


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


# ------------------------------------------------------------------ reading the limits


def _read_text(path: str | Path) -> str | None:
    try:
        return Path(path).read_text(encoding="ascii", errors="replace")
    except OSError:
        return None


def _fields(path: str, unit: int = 1) -> dict[str, int]:
    """``Name: number`` (``/proc/meminfo``, ``/proc/self/status``: kB, ``unit`` 1024) or
    ``name number`` lines (a cgroup's ``memory.stat``) as a mapping to bytes."""
    text = _read_text(path) or ""
    return {m.group(1): int(m.group(2)) * unit
            for m in re.finditer(r"^(\w+):?\s+(\d+)", text, re.MULTILINE)}


def _read_int(path: str | Path) -> int | None:
    text = _read_text(path)
    try:
        return None if text is None else int(text.strip())
    except ValueError:   # "max": no cgroup limit
        return None


def meminfo() -> dict[str, int]:
    """``/proc/meminfo`` in bytes (``MemTotal``, ``MemAvailable``, ``SwapTotal``, ...);
    empty where it cannot be read."""
    return _fields("/proc/meminfo", 1024)


def process_memory() -> tuple[int, int] | None:
    """This process's resident size (``VmRSS``) and mapped size (``VmSize``) in bytes, from
    ``/proc/self/status``; None where they cannot be read."""
    f = _fields("/proc/self/status", 1024)
    if "VmRSS" not in f or "VmSize" not in f:
        return None
    return f["VmRSS"], f["VmSize"]


PROC_CGROUP = "/proc/self/cgroup"
CGROUP_ROOTS = {"v2": Path("/sys/fs/cgroup"), "v1": Path("/sys/fs/cgroup/memory")}
_CGROUP_FILES = {"v2": ("memory.max", "memory.current", "inactive_file"),
                 "v1": ("memory.limit_in_bytes", "memory.usage_in_bytes",
                        "total_inactive_file")}


def _cgroup_dirs() -> list[tuple[Path, str, str, str]]:
    """The memory cgroup folders of this process, innermost first, each with the names of
    its limit, usage and inactive-file fields: v2 (``0::/path``) or v1 (``N:memory:/path``);
    the path's folders that exist here (in a container the path may be the host's, and the
    container's own cgroup is the mount's root)."""
    found: list[tuple[Path, str, str, str]] = []
    for line in (_read_text(PROC_CGROUP) or "").splitlines():
        hid, _, rest = line.partition(":")
        controllers, _, rel = rest.partition(":")
        if hid == "0" and controllers == "":
            version = "v2"
        elif "memory" in controllers.split(","):
            version = "v1"
        else:
            continue
        names = _CGROUP_FILES[version]
        parts = [x for x in rel.strip("/").split("/") if x]
        for i in range(len(parts), -1, -1):
            d = CGROUP_ROOTS[version].joinpath(*parts[:i])
            if (d / names[0]).exists():
                found.append((d, *names))
    return found


def cgroup_memory() -> tuple[int, int] | None:
    """The tightest memory limit of this process's cgroups and that cgroup's use less its
    reclaimable page cache (``inactive_file``), in bytes; None without a limit."""
    best: tuple[int, int] | None = None
    for d, limit_name, usage_name, inactive in _cgroup_dirs():
        limit = _read_int(d / limit_name)
        if limit is None or limit >= NO_CGROUP_LIMIT or (best and best[0] <= limit):
            continue
        used = _read_int(d / usage_name) or 0
        cache = _fields(str(d / "memory.stat")).get(inactive, 0)
        best = (limit, max(0, used - cache))
    return best


def address_space_limit() -> int | None:
    """The soft ``RLIMIT_AS`` (``ulimit -v``) in bytes, or None where none is set."""
    try:
        import resource

        soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    except (ImportError, OSError, ValueError):   # pragma: no cover - not POSIX
        return None
    return soft if soft != resource.RLIM_INFINITY and soft > 0 else None


def memory_limits(max_memory: str | int | None, *, soft: bool = True) -> list[Limit]:
    """The limits an estimate is decided against (docs/learning.md, "Resource preflight").

    Hard: ``max_memory`` where given, else the machine's memory (``MemTotal + SwapTotal``);
    the cgroup's limit; ``RLIMIT_AS``. Soft, only without ``max_memory`` (the user's figure
    replaces the machine's) and with ``soft``: ``MemAvailable`` plus what this process
    holds, and the cgroup's limit less what its other processes use. A bad size is a
    :class:`ResourceError`."""
    out: list[Limit] = []
    held = (process_memory() or (0, 0))[0]
    info = meminfo()
    if max_memory is not None:
        n = max_memory if isinstance(max_memory, int) else parse_size(max_memory)
        out.append(Limit(n, "--max-memory", True, raise_it="set a higher --max-memory"))
    elif "MemTotal" in info:
        out.append(Limit(info["MemTotal"] + info.get("SwapTotal", 0),
                         "the machine's memory, MemTotal + SwapTotal in /proc/meminfo", True,
                         raise_it="set --max-memory to go on anyway"))
    group = cgroup_memory()
    if group is not None:
        out.append(Limit(group[0], "the cgroup's memory limit", True,
                         raise_it="raise the cgroup's memory limit"))
    vm = address_space_limit()
    if vm is not None:
        out.append(Limit(vm, "the address-space limit, ulimit -v", True, address_space=True,
                         raise_it="raise ulimit -v"))
    if max_memory is None and soft:
        if "MemAvailable" in info:
            out.append(Limit(info["MemAvailable"] + held, "MemAvailable", False))
        if group is not None:
            out.append(Limit(max(0, group[0] - group[1]) + held,
                             "the cgroup's limit less its other processes' use", False))
    return out


# ------------------------------------------------------------------ deciding


_RECORD: ContextVar[list[int] | None] = ContextVar("tltlc_memory_record", default=None)


@contextmanager
def recorded_estimates() -> Iterator[list[int]]:
    """The estimates (bytes: held now plus the parts) decided inside, in order: what
    benchmarks/preflight.py compares with the measured peak."""
    seen: list[int] = []
    token = _RECORD.set(seen)
    try:
        yield seen
    finally:
        _RECORD.reset(token)


_MALLINFO: list[Callable[[], int] | None] = []


def allocator_free() -> int:
    """The bytes the C allocator keeps free for reuse (glibc's ``mallinfo2().fordblks``):
    resident, yet what the next allocations take first; 0 where it cannot be told (another
    C library, not Linux)."""
    if not _MALLINFO:
        _MALLINFO.append(_mallinfo2())
    fn = _MALLINFO[0]
    return 0 if fn is None else fn()


def _mallinfo2() -> Callable[[], int] | None:
    try:
        import ctypes

        fn = ctypes.CDLL(None).mallinfo2
    except (ImportError, OSError, AttributeError):   # not glibc 2.33 or newer
        return None

    class Info(ctypes.Structure):
        _fields_ = [(name, ctypes.c_size_t) for name in (
            "arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks",
            "uordblks", "fordblks", "keepcost")]

    fn.restype = Info
    return lambda: int(fn().fordblks)


def estimate(parts: list[Part]) -> tuple[int, int]:
    """The resident and the mapped size this process will reach once ``parts`` are
    allocated: what it holds now (``VmRSS``, ``VmSize``), less what its allocator keeps free
    for reuse (:func:`allocator_free`), plus the parts not held yet, and never less than it
    holds now; where the process's size cannot be read, :data:`BASE_BYTES` plus every
    part."""
    now = process_memory()
    if now is None:
        total = BASE_BYTES + sum(p.bytes for p in parts)
        return total, total
    coming = sum(p.bytes for p in parts if not p.held) - allocator_free()
    return now[0] + max(0, coming), now[1] + max(0, coming)


def decide(task: str, parts: list[Part], limits: list[Limit], doc: str = DOC,
           warn: bool = True, error: type[ResourceError] = ResourceError) -> bool:
    """Raise ``error`` (:class:`ResourceError`) when the estimate of ``parts``
    (:func:`estimate`) exceeds a hard limit (naming the tightest), warn
    (:class:`MemoryWarning`, where ``warn``) when it exceeds only a soft one; whether it
    exceeded a soft one."""
    if not parts:
        return False
    resident, mapped = estimate(parts)
    seen = _RECORD.get()
    if seen is not None:
        seen.append(resident)
    over = []   # (need / limit, need, limit); 3000 agents' need has thousands of digits
    for lim in limits:
        need = mapped if lim.address_space else resident
        if need > lim.bytes:
            over.append((min(need, 1 << 900) / max(lim.bytes, 1), need, lim))
    if not over:
        return False
    big = max(parts, key=lambda p: p.bytes)
    largest = f"the largest part is {big.what}, {size(big.bytes)} ({big.factors})"
    hard = [o for o in over if o[2].hard]
    if hard:
        _, need, lim = max(hard, key=lambda o: o[0])
        kind = "address space" if lim.address_space else "memory"
        raise_it = f", or {lim.raise_it}" if lim.raise_it else ""
        raise error(
            f"{big.field}: {task} needs about {size(need)} of {kind}, more than the "
            f"{size(lim.bytes)} available ({lim.source}); {largest}",
            hint=f"lower {big.change}{raise_it} ({doc})")
    if warn:
        _, need, lim = max(over, key=lambda o: o[0])
        warnings.warn(f"warning: {big.field}: {task} needs about {size(need)} of memory, "
                      f"more than the {size(lim.bytes)} that other processes leave free now "
                      f"({lim.source}); going on; {largest}", MemoryWarning, stacklevel=3)
    return True


def refuse(task: str, parts: list[Part], max_memory: str | int | None = None,
           doc: str = DOC) -> None:
    """Decide the estimate of ``parts`` against :func:`memory_limits` of ``max_memory``:
    a :class:`ResourceError` over a hard limit, a :class:`MemoryWarning` over a soft one."""
    decide(task, parts, memory_limits(max_memory), doc)


@dataclass
class Budget:
    """The limits a command's searches check against (:func:`memory_budget`); it warns
    once."""

    limits: list[Limit]
    automaton: bool = False   # the command's --max-states bounds the automaton (compile):
    #                           the message names it
    warned: bool = False

    def check(self, task: str, parts: list[Part], doc: str = DOC,
              error: type[ResourceError] = ResourceError) -> None:
        if decide(task, parts, self.limits, doc, warn=not self.warned, error=error):
            self.warned = True


_BUDGET: ContextVar[Budget | None] = ContextVar("tltlc_memory_budget", default=None)


def budget() -> Budget | None:
    """The budget of the command running now, or None (no check)."""
    return _BUDGET.get()


@contextmanager
def memory_budget(max_memory: str | int | None, *, automaton: bool = False,
                  soft: bool = True) -> Iterator[Budget | None]:
    """Check the searches run inside against ``--max-memory`` and the process's limits
    (:func:`memory_limits`; without ``soft``, its hard limits alone); a bad size is refused
    here, before any work. ``automaton``: the command's ``--max-states`` bounds the
    automaton construction (``compile``), the setting its messages name."""
    limits = memory_limits(max_memory, soft=soft)
    token = _BUDGET.set(Budget(limits, automaton) if limits else None)
    try:
        yield _BUDGET.get()
    finally:
        _BUDGET.reset(token)


SEARCH_DOC = 'docs/performance.md, "Memory: every world search behind the preflight"'


@contextmanager
def search_memory() -> Iterator[Budget | None]:
    """The budget of a world search that must never outgrow the process (the world
    energy's, the planner's): the command's, where one is open, else one of the process's
    hard limits alone (``memory_budget(None, soft=False)``: the machine's memory, the
    cgroup's limit, ``ulimit -v``; no warning). A refusal inside, up front or as the search
    grows, leaves as a :class:`SearchMemoryError`, with the same message and hint."""
    try:
        if budget() is not None:
            yield budget()
        else:
            with memory_budget(None, soft=False) as b:
                yield b
    except SearchMemoryError:
        raise
    except ResourceError as err:
        raise SearchMemoryError(err.message, hint=err.hint) from None


def check_search(task: str, parts: list[Part]) -> None:
    """Decide the up-front estimate of a world search (``parts``) against the open budget
    (:func:`search_memory` opens one): a :class:`SearchMemoryError` over a hard limit, a
    warning (once per budget) over a soft one; nothing without a budget (no limit known)."""
    b = budget()
    if b is not None:
        b.check(task, parts, SEARCH_DOC, error=SearchMemoryError)
