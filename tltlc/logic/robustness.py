"""Quantitative semantics (robustness) of TLTL over finite traces.

See ``docs/semantics.md`` for the equations. Values are computed for every position at
once, vectorized over a batch of traces: each sub-formula becomes an array ``[B, n+1]``.
Atom values are clipped to ``[-rho_max, rho_max]`` so that no inf or NaN ever leaves.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from ..errors import TraceError
from . import syntax as S
from .printer import predicate_text, term_text

DEFAULT_RHO_MAX = 1.0e6


class _Columns:
    """Resolves predicate and term texts to arrays ``[B, n+1]``."""

    def __init__(self, values: np.ndarray, names: Sequence[str], rho_max: float):
        self.values = values
        self.index = {name: i for i, name in enumerate(names)}
        self.rho_max = rho_max

    def column(self, key: str) -> np.ndarray | None:
        """Values read from the trace, clipped to [-rho_max, rho_max] (so arithmetic on
        them stays finite: no inf - inf, no 0 * inf)."""
        i = self.index.get(key)
        if i is None:
            return None
        return np.clip(self.values[:, :, i], -self.rho_max, self.rho_max)

    def predicate(self, p: S.Predicate) -> np.ndarray:
        text = predicate_text(p)
        col = self.column(text)
        if col is None:
            if isinstance(p, S.Atom):
                raise TraceError(
                    f"the trace has no values for the atom {text!r}",
                    hint="give a sequence of values for every atom of the formula",
                )
            left, right = self.term(p.left), self.term(p.right)
            col = left - right if p.op == ">=" else right - left
        return np.clip(col, -self.rho_max, self.rho_max)

    def term(self, t: S.Term) -> np.ndarray:
        if isinstance(t, S.Num):
            return np.full(self.values.shape[:2], float(t.value))
        if isinstance(t, S.Neg):
            return -self.term(t.operand)
        if isinstance(t, S.Arith):
            a, b = self.term(t.left), self.term(t.right)
            return a + b if t.op == "+" else a - b if t.op == "-" else a * b
        col = self.column(term_text(t))
        if col is None:
            raise TraceError(
                f"the trace has no values for the term {term_text(t)!r}",
                hint="give values for each comparison or for each term inside it",
            )
        return col


def _eval(f: S.Formula, cols: _Columns, memo: dict) -> np.ndarray:
    key = f
    if key in memo:
        return memo[key]
    r = cols.rho_max
    B, T = cols.values.shape[:2]
    if isinstance(f, S.Const):
        out = np.full((B, T), r if f.value else -r)
    elif isinstance(f, (S.Atom, S.Compare)):
        out = cols.predicate(f)
    elif isinstance(f, S.Not):
        out = -_eval(f.operand, cols, memo)
    elif isinstance(f, S.And):
        out = np.minimum(_eval(f.left, cols, memo), _eval(f.right, cols, memo))
    elif isinstance(f, S.Or):
        out = np.maximum(_eval(f.left, cols, memo), _eval(f.right, cols, memo))
    elif isinstance(f, S.Implies):
        out = np.maximum(-_eval(f.left, cols, memo), _eval(f.right, cols, memo))
    elif isinstance(f, S.Iff):
        a, b = _eval(f.left, cols, memo), _eval(f.right, cols, memo)
        out = np.minimum(np.maximum(-a, b), np.maximum(-b, a))
    elif isinstance(f, S.Xor):
        a, b = _eval(f.left, cols, memo), _eval(f.right, cols, memo)
        out = np.maximum(np.minimum(a, -b), np.minimum(-a, b))
    elif isinstance(f, S.Next):
        a = _eval(f.operand, cols, memo)
        out = np.empty_like(a)
        out[:, :-1] = a[:, 1:]
        out[:, -1] = -r
    elif isinstance(f, S.WeakNext):
        a = _eval(f.operand, cols, memo)
        out = np.empty_like(a)
        out[:, :-1] = a[:, 1:]
        out[:, -1] = r
    elif isinstance(f, S.Eventually):
        a = _eval(f.operand, cols, memo)
        out = np.maximum.accumulate(a[:, ::-1], axis=1)[:, ::-1]
    elif isinstance(f, S.Always):
        a = _eval(f.operand, cols, memo)
        out = np.minimum.accumulate(a[:, ::-1], axis=1)[:, ::-1]
    elif isinstance(f, S.Until):
        # U(t) = max(b(t), min(a(t), U(t+1))),  U(n+1) = -rho_max
        a, b = _eval(f.left, cols, memo), _eval(f.right, cols, memo)
        out = np.empty_like(a)
        nxt = np.full(B, -r)
        for t in range(T - 1, -1, -1):
            nxt = np.maximum(b[:, t], np.minimum(a[:, t], nxt))
            out[:, t] = nxt
    elif isinstance(f, (S.Release, S.WeakUntil)):
        # R(t) = min(b(t), max(a(t), R(t+1))),  W(t) = max(b(t), min(a(t), W(t+1))),
        # R(n+1) = W(n+1) = +rho_max
        a, b = _eval(f.left, cols, memo), _eval(f.right, cols, memo)
        out = np.empty_like(a)
        nxt = np.full(B, r)
        release = isinstance(f, S.Release)
        for t in range(T - 1, -1, -1):
            if release:
                nxt = np.minimum(b[:, t], np.maximum(a[:, t], nxt))
            else:
                nxt = np.maximum(b[:, t], np.minimum(a[:, t], nxt))
            out[:, t] = nxt
    elif isinstance(f, S.Then):
        # T(t) = max(min(a(t), Fb(t+1)), T(t+1)),  T(n+1) = Fb(n+1) = -rho_max
        a, b = _eval(f.left, cols, memo), _eval(f.right, cols, memo)
        out = np.empty_like(a)
        nxt = np.full(B, -r)
        fb_next = np.full(B, -r)
        for t in range(T - 1, -1, -1):
            nxt = np.maximum(np.minimum(a[:, t], fb_next), nxt)
            out[:, t] = nxt
            fb_next = np.maximum(fb_next, b[:, t])
    else:  # pragma: no cover
        raise TypeError(f"not a formula: {f!r}")
    memo[key] = out
    return out


def _check(values: np.ndarray) -> np.ndarray:
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 3 or values.shape[1] < 1:
        raise TraceError(
            "a batch of traces must have shape [B, n+1, atoms] with n+1 >= 1",
            hint="a trace has at least one position",
        )
    if np.isnan(values).any():
        raise TraceError("the trace contains NaN", hint="every value must be a number")
    return values


def robustness_batch(
    formula: S.Formula,
    values: np.ndarray,
    names: Sequence[str] | None = None,
    rho_max: float = DEFAULT_RHO_MAX,
    *,
    all_positions: bool = False,
) -> np.ndarray:
    """Robustness of ``formula`` at position 0 of each trace in a batch.

    ``values`` has shape ``[B, n+1, k]``; column ``j`` holds the values of ``names[j]``
    (default: the formula's predicates in order of first appearance, as in ``fspa.json``).
    A name may be a predicate's text (``dist(r1, s3) <= 2``) or a term inside a comparison
    (``dist(r1, s3)``). Returns ``[B]``, or ``[B, n+1]`` with ``all_positions``.
    """
    if not (np.isfinite(rho_max) and rho_max > 0):
        raise TraceError("rho_max must be a positive finite number")
    values = _check(values)
    if names is None:
        names = [predicate_text(p) for p in S.predicates(formula)]
    if values.shape[2] != len(names):
        raise TraceError(f"the batch has {values.shape[2]} columns but {len(names)} names")
    out = _eval(formula, _Columns(values, names, float(rho_max)), {})
    return out if all_positions else out[:, 0].copy()


def robustness_of_prefixes(
    formula: S.Formula,
    trace_values: Callable[[np.ndarray, int], np.ndarray],
    lengths: np.ndarray,
    names: Sequence[str] | None = None,
    rho_max: float = DEFAULT_RHO_MAX,
) -> np.ndarray:
    """Robustness of ``formula`` on traces of different lengths: row ``i`` is the trace
    ``x_0 .. x_{T_i}`` (``T_i = lengths[i]``), whose values ``[len(rows), T + 1, k]``
    ``trace_values(rows, T)`` gives for the rows of one length at a time. Returns ``[B]``.
    The one trajectory robustness of the game (the ``robustness`` reward) and of
    ``tltlc evaluate``."""
    lengths = np.asarray(lengths)
    out = np.zeros(len(lengths))
    for T in np.unique(lengths):
        rows = np.flatnonzero(lengths == T)
        out[rows] = robustness_batch(formula, trace_values(rows, int(T)), names, rho_max)
    return out


def robustness(
    formula: S.Formula, trace: Mapping[str, Sequence[float]], rho_max: float = DEFAULT_RHO_MAX
) -> float:
    """Robustness of ``formula`` at position 0 of one trace (atom text -> values)."""
    names = list(trace)
    lengths = {len(trace[n]) for n in names}
    if len(lengths) > 1:
        raise TraceError("all sequences of a trace must have the same length")
    n1 = lengths.pop() if lengths else 1
    values = np.zeros((1, n1, len(names)))
    for j, name in enumerate(names):
        values[0, :, j] = np.asarray(trace[name], dtype=np.float64)
    return float(robustness_batch(formula, values, names, rho_max)[0])
