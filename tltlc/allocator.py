"""The C allocator's settings for the training and evaluation loops (docs/performance.md,
"The allocator").

Every step of a batch allocates and frees NumPy temporaries of a few megabytes (a
``[K, N]`` array of a PPO update over 250 000 decisions is 12 MB). glibc's ``malloc`` serves
blocks from 128 KiB to 32 MiB (its dynamic threshold) with ``mmap`` and gives the pages back
to the kernel on ``free``, and trims the heap top beyond 128 KiB: the next temporary of the
same size is mapped again and every one of its pages faults and is zeroed by the kernel.
On the paper task at 500 seeds that was a third of a PPO run's time in the kernel.

:func:`keep_freed_memory` raises the mmap threshold and the trim threshold (``mallopt``),
so freed temporaries stay in the process's heap and are reused. It changes no number (the
arrays' contents never depend on where they live); the price is that the heap keeps its
peak size until the process ends. Without glibc (macOS, musl) it does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD = -1, -2, -3   # glibc's malloc.h
MMAP_THRESHOLD = 1 << 30      # blocks below 1 GiB come from the heap
TRIM_THRESHOLD = (1 << 31) - 1   # keep up to 2 GiB of free heap top (mallopt takes an int)
TOP_PAD = 256 << 20           # grow the heap 256 MiB at a time

_done: bool | None = None


def keep_freed_memory() -> bool:
    """Set the allocator as the module docstring says, once per process (a forked child
    inherits it); returns whether glibc took the settings."""
    global _done
    if _done is not None:
        return _done
    _done = False
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):   # not glibc
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    _done = all([mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1,
                 mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1,
                 mallopt(M_TOP_PAD, TOP_PAD) == 1])
    return _done
