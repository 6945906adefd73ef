"""Resource preflight: the memory a training or an evaluation needs, estimated from its
settings before anything is allocated (docs/learning.md, "Resource preflight").

The big arrays are known from the settings: the policy tables, the learner's traces of a
batch of episodes, the curves, the environment's joint tables and evaluate's rollouts. The
estimate is an upper bound within about 2x; when it exceeds the memory available (Linux:
``MemAvailable`` of ``/proc/meminfo``, the cgroup's ``memory.max`` and ``RLIMIT_AS``, where
set) or ``--max-memory``, the run is refused with a :class:`ResourceError` that names the
estimate, its largest part and the settings to change.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ..errors import TltlcError
from ..game.env import MAX_JOINT_ENTRIES
from ..limits import size_text
from ..product.dynamics import num_actions
from ..world.model import World
from .config import TrainConfig

FLOAT = 8
UNITS = {"": 1, "b": 1, "k": 1 << 10, "kb": 1 << 10, "kib": 1 << 10, "m": 1 << 20,
         "mb": 1 << 20, "mib": 1 << 20, "g": 1 << 30, "gb": 1 << 30, "gib": 1 << 30,
         "t": 1 << 40, "tb": 1 << 40, "tib": 1 << 40}
BASE_BYTES = 200 << 20
"""What any call holds before its arrays: the interpreter, numpy, the task (about 200 MiB)."""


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


def _size(n: float) -> str:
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


def _limit(max_memory: str | int | None) -> tuple[int, str] | None:
    if max_memory is None:
        return available_memory()
    n = max_memory if isinstance(max_memory, int) else parse_size(max_memory)
    return n, "--max-memory"


def _refuse(task: str, parts: list[Part], max_memory: str | int | None) -> None:
    total = BASE_BYTES + sum(p.bytes for p in parts)
    limit = _limit(max_memory)
    if limit is None or total <= limit[0]:
        return
    big = max(parts, key=lambda p: p.bytes)
    raise ResourceError(
        f"{big.field}: {task} needs about {_size(total)} of memory, more than the "
        f"{_size(limit[0])} available ({limit[1]}); the largest part is {big.what}, "
        f"{_size(big.bytes)} ({big.factors})",
        hint=f"lower {big.change}, or set a higher --max-memory (docs/learning.md, "
        "\"Resource preflight\")")


def _sizes(world: World) -> tuple[int, int, int, int]:
    n = len(world.agents)
    V = world.graph.num_vertices
    A = max(num_actions(world, i) for i in range(n))
    return n, V, A, world.horizon


def _joint_bytes(world: World, Q: int, k: int) -> int:
    n_pos = 1
    for a in world.agents:
        n_pos *= len(a.reach)
    entries = (n_pos << len(world.requests)) * (3 * Q + k)
    return 2 * FLOAT * entries if entries <= MAX_JOINT_ENTRIES else 0


def train_parts(cfg: TrainConfig, world: World, Q: int, k: int) -> list[Part]:
    """The big arrays of a training of ``cfg`` in ``world`` with an FSPA of ``Q`` states
    over ``k`` predicates, each with the formula of its size."""
    n, V, A, H = _sizes(world)
    S, M, E = cfg.seeds, cfg.memory, cfg.episodes
    seeds = f"seeds {S}"
    parts = [Part("the curves", 17 * E * S, f"17 bytes x episodes {E} x {seeds}",
                  "--episodes or --seeds", "episodes" if E >= S else "seeds")]
    if cfg.algo == "qlearning":
        parts.append(Part("the Q tables", 3 * FLOAT * S * n * V * A,
                          f"24 bytes x {seeds} x {n} agents x {V} vertices x {A} actions",
                          "--seeds", "seeds"))
        B = 1
    else:
        parts.append(Part("the policy tables", 4 * FLOAT * S * n * M * V * (A + M),
                          f"32 bytes x {seeds} x {n} agents x memory {M} x {V} vertices x "
                          f"({A} actions + memory {M})", "--memory or --seeds",
                          "memory" if M >= 10 else "seeds"))
        B = cfg.ppo_batch if cfg.algo == "ppo" else 1
    rows = S * B
    batch = f"ppo_batch {B} x " if cfg.algo == "ppo" else ""
    name = {"ppo": "PPO's", "gaps": "GAPS's", "qlearning": "Q-learning's"}[cfg.algo]
    change = ("--seeds, ppo_batch, the world's horizon or --memory" if cfg.algo == "ppo"
              else "--seeds, the world's horizon or --memory")
    # the field named first: the largest factor against its ordinary size
    ratios = {"seeds": S / 100, "horizon": H / 100, "memory": M / 10}
    if cfg.algo == "ppo":
        ratios["ppo_batch"] = B / 8
    parts.append(Part(f"{name} traces of a batch of episodes",
                      2 * FLOAT * H * rows * n * (A + M + 32),
                      f"16 bytes x horizon {H} x {seeds} x {batch}{n} agents x "
                      f"({A} actions + memory {M} + 32)", change,
                      max(ratios, key=lambda key: ratios[key])))
    parts.append(Part("the joint tables", _joint_bytes(world, Q, k), "the world's size",
                      "the world's agents or requests", "world"))
    return parts


def check_train(cfg: TrainConfig, world: World, Q: int, k: int,
                max_memory: str | int | None = None) -> None:
    """Refuse a training whose estimated memory exceeds the limit (:class:`ResourceError`)."""
    _refuse("the training", train_parts(cfg, world, Q, k), max_memory)


def check_evaluate(cfg: TrainConfig, world: World, episodes: int, batch_rows: int,
                   max_memory: str | int | None = None) -> None:
    """Refuse an evaluation of ``episodes`` rollouts per seed whose estimated memory
    exceeds the limit; ``batch_rows`` is how many rollouts evaluate steps together."""
    n, V, A, H = _sizes(world)
    S, M, K = cfg.seeds, cfg.memory, episodes
    rows = min(S, max(1, batch_rows // K)) * K if K else 0
    parts = [
        Part("the stochastic rollouts", rows * (4 * FLOAT * H * n + 40 * FLOAT),
             f"rollouts stepped together {rows} (max(1, {batch_rows} // episodes {K}) "
             f"seeds x episodes {K}) x (32 bytes x horizon {H} x {n} agents + 320)",
             "--episodes", "--episodes"),
        Part("the greedy rollouts", S * H * n * 2 * FLOAT,
             f"16 bytes x seeds {S} x horizon {H} x {n} agents", "the run's seeds", "seeds"),
        Part("the policy tables", FLOAT * S * n * M * V * (A + M),
             f"8 bytes x seeds {S} x {n} agents x memory {M} x {V} vertices x "
             f"({A} actions + memory {M})", "the run's memory", "memory"),
    ]
    _refuse("the evaluation", parts, max_memory)
