"""What the benchmarks and experiments print about the machine they ran on."""

from __future__ import annotations

import contextlib
import platform
import subprocess  # nosec B404 - list argv, no shell
from collections.abc import Iterator
from pathlib import Path


def cpu_name() -> str:
    """The CPU's model name (from /proc/cpuinfo where there is one)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


@contextlib.contextmanager
def baseline_worktree(repo: Path, rev: str, scratch: Path) -> Iterator[Path]:
    """Revision ``rev`` of ``repo`` checked out (detached) in ``scratch/baseline`` for the
    duration of the block: a baseline to import through ``PYTHONPATH`` in the same run."""
    base = scratch / "baseline"
    subprocess.run(["git", "-C", str(repo), "worktree", "add", "--detach", str(base), rev],
                   check=True, capture_output=True)
    try:
        yield base
    finally:
        subprocess.run(["git", "-C", str(repo), "worktree", "remove", "--force", str(base)],
                       check=False, capture_output=True)
