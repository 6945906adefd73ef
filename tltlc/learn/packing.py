"""Row-packed tables in a learner's state (``checkpoint.npz``, the shards' states).

A learner's tables are ``[S, ..., K]`` arrays of rows (one row per seed, agent, memory node
and observation). With a clock in the observation most rows are never visited, so most rows
of the parameters, of Adam's moments and of the best parameters seen are still what they
were at the start. A packed table ``name`` is stored as two arrays:

- ``mask_<name>``: bool ``[S, ...]``, the rows that differ, bit for bit, from a reference
  (the table's initial rows, zeros, or another table of the same state);
- ``rows_<name>``: ``[N, K]``, those rows in C order (``N`` = the mask's count).

Packing is lossless (the comparison is on the bits, so ``-0.0`` and NaN payloads survive),
and both arrays are per seed first in C order, so the states of consecutive seed ranges
merge by concatenation and split by the mask's counts (:func:`slice_state`). A reader also
takes the dense array ``name`` (checkpoints written before packing).
"""

from __future__ import annotations

import numpy as np

MASK, ROWS = "mask_", "rows_"


def pack(out: dict[str, np.ndarray], name: str, table: np.ndarray,
         reference: np.ndarray | float) -> None:
    """Put ``table`` (``[S, ..., K]``, float64) into ``out`` as the rows that differ from
    ``reference`` (broadcastable to it)."""
    ref = np.broadcast_to(np.asarray(reference, dtype=np.float64), table.shape)
    bits = np.ascontiguousarray(table, dtype=np.float64).view(np.uint64)
    mask = (bits != ref.view(np.uint64)).any(axis=-1)
    out[MASK + name] = mask
    out[ROWS + name] = table[mask]


def unpack(arrays: dict[str, np.ndarray], name: str, table: np.ndarray,
           reference: np.ndarray | float) -> None:
    """Set ``table`` (``[S, ..., K]``, in place) from ``arrays``: the dense ``name`` or its
    packed pair (the rows not in the mask from ``reference``). Raises ``KeyError`` for a
    missing array and ``ValueError`` for arrays that do not fit ``table``."""
    if name in arrays:
        dense = np.asarray(arrays[name])
        if dense.shape != table.shape:
            raise ValueError(f"{name} has shape {dense.shape}, not {table.shape}")
        table[...] = dense
        return
    if MASK + name not in arrays and ROWS + name not in arrays:
        raise KeyError(name)
    mask, rows = np.asarray(arrays[MASK + name]), np.asarray(arrays[ROWS + name])
    if mask.dtype != np.bool_ or mask.shape != table.shape[:-1]:
        raise ValueError(f"{MASK + name} must be bool of shape {table.shape[:-1]}, not "
                         f"{mask.dtype} {mask.shape}")
    want = (int(np.count_nonzero(mask)), table.shape[-1])
    if rows.dtype.kind != "f" or rows.shape != want:
        raise ValueError(f"{ROWS + name} must be float of shape {want} (the mask's rows), "
                         f"not {rows.dtype} {rows.shape}")
    table[...] = reference
    table[mask] = rows


def slice_state(params: dict[str, np.ndarray], lo: int, hi: int,
                shared: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The arrays of seeds ``lo .. hi - 1`` of a state (``shared`` keys are not per seed;
    packed rows are cut at the counts of their mask)."""
    out: dict[str, np.ndarray] = {}
    for k, v in params.items():
        if k in shared:
            out[k] = v
        elif k.startswith(ROWS) and MASK + k[len(ROWS):] in params:
            mask = params[MASK + k[len(ROWS):]]
            counts = np.count_nonzero(mask.reshape(len(mask), -1), axis=1)
            edges = np.concatenate([[0], np.cumsum(counts)])
            out[k] = v[edges[lo]:edges[hi]]
        else:
            out[k] = v[lo:hi]
    return out
