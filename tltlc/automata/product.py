"""Conjunctions kept apart: a spec's top-level conjuncts compiled into their own automata and
stepped together, never multiplied out (docs/semantics.md, "Decomposed automata").

A formula ``phi_1 & ... & phi_m`` (definitions expanded, ``&`` flattened at the top) is
split into its conjuncts; conjuncts that share an atom are *grouped* (one automaton for the
group, when that automaton has at most ``GROUP_MAX_STATES`` states; else its conjuncts stay
apart). Each group is compiled by :func:`~tltlc.automata.fspa.compile_formula` as usual:
its *component*. The product automaton ``A = A_1 x ... x A_K`` reads the letters of the
union of the components' predicates; each component reads its own columns:

    δ((q_1..q_K), x) = (δ_1(q_1, x|_1), ..., δ_K(q_K, x|_K))
    final(q) = every q_c final          trap(q) = some q_c is its component's trap

The language is exactly the conjunction's (a finite trace satisfies ``phi_1 & ... &
phi_m`` iff it satisfies every conjunct, iff every component accepts it), so the
decomposed automaton and the monolithic one agree on every trace; the tests check this
against the monolithic automaton and MONA on random conjunctions.

A product state is one integer, the mixed-radix *code* ``q = sum_c q_c * mult_c`` with
``mult_c = Q_1 * ... * Q_{c-1}`` (component 0 the fastest digit), so that the game keeps
one int64 per episode; the product may have up to ``2^62`` codes. Only the states a run
reaches are ever built; nothing of size ``prod Q_c`` is allocated.

The energy of a product state (paper, Eqs. 4-6, unit weights) is

    J(q) = max_c J_c(q_c)

a lower bound of the monolithic automaton's ``J`` of the same state: a path of the
monolithic automaton to acceptance changes the state of every component along the way, so
its projection on component ``c`` is a path of ``c`` to acceptance with at most as many
changes (``J_mono >= J_c`` for every ``c``). It is equal where one component's path is the
longest and the others can move along with it; ``tests/test_decompose.py`` checks
``J <= J_mono`` on random conjunctions.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import CompileLimitError
from ..logic import syntax as S
from ..logic.printer import to_text
from .energy import Energy, energy
from .fspa import DEFAULT_MAX_STATES, Fspa, compile_formula, last_state, run_states
from .tables import MAX_COLUMNS, CubeTable

DECOMPOSE_MODES = ("auto", "never", "always")
GROUP_MAX_STATES = 256      # a group of conjuncts sharing atoms: one automaton up to this
AUTO_MONOLITHIC = 1024      # auto: monolithic when the components' product is at most this
MAX_CODE = 1 << 62          # product state codes are int64
MAX_COMPONENT_LETTER_BITS = 16   # a component's δ as one [Q_c, 2^k_c] table up to this


def conjuncts(formula: S.Formula) -> list[S.Formula]:
    """The top-level conjuncts of ``formula``, left to right (``a & (b & c)`` -> a, b, c)."""
    out: list[S.Formula] = []
    stack = [formula]
    while stack:
        f = stack.pop()
        if isinstance(f, S.And):
            stack.append(f.right)
            stack.append(f.left)
        else:
            out.append(f)
    return out


def atom_groups(parts: Sequence[S.Formula]) -> list[list[int]]:
    """The conjuncts (by index) grouped by shared atoms: connected components of the graph
    whose edges join two conjuncts with an atom in common; groups in order of their first
    conjunct, each group's conjuncts in order."""
    parent = list(range(len(parts)))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    owner: dict[S.Predicate, int] = {}
    for i, f in enumerate(parts):
        for p in S.predicates(f):
            if p in owner:
                a, b = find(owner[p]), find(i)
                if a != b:
                    parent[max(a, b)] = min(a, b)
            else:
                owner[p] = i
    groups: dict[int, list[int]] = {}
    for i in range(len(parts)):
        groups.setdefault(find(i), []).append(i)
    return [groups[k] for k in sorted(groups)]


def _conjunction(parts: Sequence[S.Formula]) -> S.Formula:
    f = parts[0]
    for g in parts[1:]:
        f = S.And(f, g)
    return f


@dataclass(frozen=True)
class ProductFspa:
    """The product of component automata over the union of their predicates (module
    docstring). ``columns[c]`` are component ``c``'s predicates' indices in
    ``predicates``; ``parts[c]`` the conjuncts (as formula texts) it holds."""

    formula: str
    predicates: tuple[str, ...]
    components: tuple[Fspa, ...]
    columns: tuple[tuple[int, ...], ...]
    parts: tuple[tuple[str, ...], ...]

    @functools.cached_property
    def predicate_nodes(self) -> tuple[S.Predicate, ...]:
        """The predicates as parsed nodes, in ``predicates`` order."""
        by_name = {n: node for c in self.components
                   for n, node in zip(c.predicates, c.predicate_nodes, strict=True)}
        return tuple(by_name[p] for p in self.predicates)

    # ------------------------------------------------------------------ the state space

    @functools.cached_property
    def sizes(self) -> np.ndarray:
        return np.array([c.num_states for c in self.components], dtype=np.int64)

    @functools.cached_property
    def mult(self) -> np.ndarray:
        m = np.ones(len(self.components), dtype=np.int64)
        for c in range(1, len(self.components)):
            m[c] = m[c - 1] * self.sizes[c - 1]
        return m

    @property
    def num_codes(self) -> int:
        """``prod Q_c``: how many product states there are (none is built)."""
        out = 1
        for c in self.components:
            out *= c.num_states
        return out

    @property
    def num_states(self) -> int:
        return self.num_codes

    @property
    def initial(self) -> int:
        return int(self.encode(np.array([[c.initial for c in self.components]]))[0])

    def encode(self, qs: np.ndarray) -> np.ndarray:
        """Component states ``[N, K]`` -> codes ``[N]``."""
        return np.asarray(qs, dtype=np.int64) @ self.mult

    def decode(self, q: np.ndarray) -> np.ndarray:
        """Codes ``[N]`` -> component states ``[N, K]``."""
        q = np.asarray(q, dtype=np.int64)
        return (q[..., None] // self.mult) % self.sizes

    @functools.cached_property
    def _final(self) -> list[np.ndarray]:
        return [np.array([s.final for s in c.states]) for c in self.components]

    @functools.cached_property
    def _trap(self) -> list[np.ndarray]:
        return [np.array([s.trap for s in c.states]) for c in self.components]

    def final_of(self, q: np.ndarray) -> np.ndarray:
        """bool: every component final."""
        qs = self.decode(q)
        out = np.ones(qs.shape[:-1], dtype=bool)
        for c, f in enumerate(self._final):
            out &= f[qs[..., c]]
        return out

    def trap_of(self, q: np.ndarray) -> np.ndarray:
        """bool: some component in its trap (no final state reachable any more)."""
        qs = self.decode(q)
        out = np.zeros(qs.shape[:-1], dtype=bool)
        for c, t in enumerate(self._trap):
            out |= t[qs[..., c]]
        return out

    @functools.cached_property
    def final_mask(self) -> StateVector:
        """``final_mask[q]``: every component final."""
        return StateVector(self.final_of, self.num_codes)

    @functools.cached_property
    def trap_mask(self) -> StateVector:
        """``trap_mask[q]``: some component in its trap."""
        return StateVector(self.trap_of, self.num_codes)

    # ------------------------------------------------------------------ stepping

    @functools.cached_property
    def _tables(self) -> list[tuple[CubeTable, np.ndarray | None, np.ndarray]]:
        """Per component: its CubeTable over its own columns, its δ as ``[Q_c * 2^k_c]``
        where small enough (else None: the diagram is walked), the letter weights of its
        columns."""
        out = []
        for comp, cols in zip(self.components, self.columns, strict=True):
            table = CubeTable(comp)
            k = len(cols)
            flat = (table.delta(table.all_letters()).reshape(-1)
                    if k <= MAX_COMPONENT_LETTER_BITS else None)
            out.append((table, flat, np.array(cols, dtype=np.int64)))
        return out

    def step_letters(self, q: np.ndarray, letters: np.ndarray) -> np.ndarray:
        """δ of codes ``q [N]`` on letters ``[N]`` (int64 bitmasks over ``predicates``)."""
        q = np.asarray(q, dtype=np.int64)
        x = np.asarray(letters, dtype=np.int64)
        qs = self.decode(q)
        out = np.zeros(len(q), dtype=np.int64)
        for c, (table, flat, cols) in enumerate(self._tables):
            k = len(cols)
            sub = ((x[:, None] >> cols[None, :]) & 1) @ (np.int64(1) << np.arange(k,
                                                                                 dtype=np.int64))
            if flat is not None:
                nq = flat[(qs[:, c] << k) + sub]
            else:
                nq = table.step(qs[:, c], sub)
            out += nq * self.mult[c]
        return out

    def start_code(self, predicates: Any, starts: np.ndarray, num_requests: int) -> int:
        """``q_0 = δ(q_init, x_0)``: the code after the first state (every agent at its
        start ``starts [n]``, nothing finished), ``predicates`` bound to the world in this
        automaton's predicate order."""
        truth = predicates.truth(np.asarray(starts, dtype=np.int64)[None, :],
                                 np.zeros((1, num_requests), dtype=bool))
        letter = truth.astype(np.int64) @ (np.int64(1) << np.arange(truth.shape[1],
                                                                    dtype=np.int64))
        return int(self.step_letters(np.array([self.initial]), letter)[0])

    def step(self, state: int, valuation: Mapping[str, bool]) -> int:
        """The successor of code ``state`` on one letter (every predicate -> truth)."""
        x = sum(1 << j for j, p in enumerate(self.predicates) if valuation[p])
        return int(self.step_letters(np.array([state]), np.array([x]))[0])

    def run(self, trace: Iterable[Mapping[str, bool]]) -> list[int]:
        """The codes after each letter, from the initial code (not included)."""
        return run_states(self.step, self.initial, trace)

    def accepts(self, trace: Sequence[Mapping[str, bool]]) -> bool:
        """Acceptance of a non-empty trace: every component final after the last letter."""
        return bool(self.final_of(np.array([last_state(self.run, trace)]))[0])

    # ------------------------------------------------------------------ energy

    @functools.cached_property
    def energies(self) -> tuple[Energy, ...]:
        """Each component's energy table (unit weights)."""
        return tuple(energy(c) for c in self.components)

    def energy_of(self, q: np.ndarray) -> np.ndarray:
        """``J(q) = max_c J_c(q_c)`` (module docstring), ``inf`` where some component
        cannot reach acceptance."""
        qs = self.decode(q)
        out = np.zeros(qs.shape[:-1])
        for c, en in enumerate(self.energies):
            J = np.array([np.inf if v is None else float(v)
                          for v in (en.J[s] for s in range(self.components[c].num_states))])
            out = np.maximum(out, J[qs[..., c]])
        return out


class StateVector:
    """A per-state table of a product automaton that is never built: ``v[q]`` for a code
    or an array of codes computes the values of those states (``fn(codes) -> array``)."""

    def __init__(self, fn, num_states: int):
        self._fn, self._n = fn, int(num_states)

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, q):
        if np.ndim(q) == 0:
            return self._fn(np.array([int(q)], dtype=np.int64))[0]
        return self._fn(np.asarray(q, dtype=np.int64))


def product_of(formula: S.Formula, components: Sequence[Fspa],
               parts: Sequence[Sequence[S.Formula]]) -> ProductFspa:
    """The :class:`ProductFspa` of compiled components: predicates are the union in order
    of first appearance in the formula."""
    names = [p for p in dict.fromkeys(n for c in components for n in c.predicates)]
    order = {p: i for i, p in enumerate(
        dict.fromkeys(p for p in _names_in(formula) if p in set(names)))}
    names.sort(key=order.__getitem__)
    if len(names) > MAX_COLUMNS:
        raise CompileLimitError(f"the spec reads {len(names)} predicates; letters hold at "
                                f"most {MAX_COLUMNS}", hint="name fewer atoms")
    col = {p: i for i, p in enumerate(names)}
    return ProductFspa(to_text(formula), tuple(names), tuple(components),
                       tuple(tuple(col[p] for p in c.predicates) for c in components),
                       tuple(tuple(to_text(f) for f in ps) for ps in parts))


def _names_in(formula: S.Formula) -> list[str]:
    from ..logic.printer import predicate_text

    return [predicate_text(p) for p in S.predicates(formula)]


def decompose(formula: S.Formula, *, max_states: int = DEFAULT_MAX_STATES,
              group_max: int = GROUP_MAX_STATES) -> ProductFspa | None:
    """The components of ``formula`` (module docstring), or None where it has one conjunct
    (or its conjuncts form one group that compiles within ``group_max`` states): nothing to
    keep apart. Every component is compiled within ``max_states`` states."""
    parts = conjuncts(formula)
    if len(parts) < 2:
        return None
    comps: list[Fspa] = []
    held: list[list[S.Formula]] = []
    for group in atom_groups(parts):
        fs = [parts[i] for i in group]
        if len(fs) > 1:
            try:
                comps.append(compile_formula(_conjunction(fs), max_states=min(group_max,
                                                                             max_states)))
                held.append(fs)
                continue
            except CompileLimitError:
                pass   # too big together: its conjuncts stay apart
        for f in fs:
            comps.append(compile_formula(f, max_states=max_states))
            held.append([f])
    if len(comps) < 2:
        return None
    prod = product_of(formula, comps, held)
    if prod.num_codes >= MAX_CODE:
        raise CompileLimitError(f"the {len(comps)} components have {prod.num_codes} product "
                                f"states, more than int64 codes hold (2^62)",
                                hint="fewer conjuncts, or conjuncts that share atoms")
    return prod


def compile_spec(formula: S.Formula, mode: str = "auto", *,
                 max_states: int = DEFAULT_MAX_STATES) -> Fspa | ProductFspa:
    """``tltlc compile --decompose MODE``: ``never``, the monolithic automaton; ``always``,
    the components wherever the formula has two or more (else the monolithic one);
    ``auto``, the components when the product of their sizes exceeds ``AUTO_MONOLITHIC``
    (the monolithic automaton would be at most that big: small automata stay as they
    always were), else the monolithic automaton."""
    if mode not in DECOMPOSE_MODES:
        raise ValueError(f"unknown decompose mode {mode!r}")
    if mode == "never":
        return compile_formula(formula, max_states=max_states)
    prod = decompose(formula, max_states=max_states)
    if prod is None or (mode == "auto" and prod.num_codes <= AUTO_MONOLITHIC):
        return compile_formula(formula, max_states=max_states)
    return prod


def component_states(fspa: Fspa | ProductFspa) -> int:
    """The states of every component together (one automaton: its states)."""
    if isinstance(fspa, ProductFspa):
        return sum(c.num_states for c in fspa.components)
    return fspa.num_states


def is_product(fspa: object) -> bool:
    return isinstance(fspa, ProductFspa)



class ProductJ:
    """The energy table of a product, ``J[q] = max_c J_c(q_c)`` (None where some component
    cannot reach acceptance), computed per code: the shape of ``Energy.J`` without a dict
    of every code."""

    def __init__(self, prod: ProductFspa):
        self._prod = prod

    def __len__(self) -> int:
        return self._prod.num_codes

    def __contains__(self, q: object) -> bool:
        return isinstance(q, int | np.integer) and 0 <= int(q) < self._prod.num_codes

    def __getitem__(self, q: int) -> float | None:
        v = float(self._prod.energy_of(np.array([int(q)]))[0])
        return None if not np.isfinite(v) else v

    def get(self, q: int, default: float | None = None) -> float | None:
        return self[q] if q in self else default


def product_energy(prod: ProductFspa) -> Energy:
    """The :class:`~tltlc.automata.energy.Energy` of a product (unit weights): ``J`` a
    :class:`ProductJ`, ``trap_value`` 1 + the largest finite value any code can have (the
    largest finite component value)."""
    from .energy import Weights

    top = 0.0
    for en in prod.energies:
        finite = [v for v in en.J.values() if v is not None]
        top = max(top, max(finite, default=0.0))
    return Energy(ProductJ(prod), 1.0 + top, Weights())  # type: ignore[arg-type]
