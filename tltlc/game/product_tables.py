"""The game's automaton tables for a decomposed automaton (:mod:`tltlc.automata.product`):
the interface of :class:`~tltlc.game.rewards.FspaTables` that the env reads, over product
state codes, with nothing of size ``prod Q_c`` built.

A step is one δ look-up per component (its own letter table, or its diagram walked where it
reads more than 16 predicates); ``final``, ``trap`` and ``terminal`` decode the codes. The
reward terms that need a per-state table of the whole automaton are refused in one line:
``rho`` (the exit guards D_q of Eq. 2), ``Jw`` and ``phi`` (the world energy, a joint world
search). ``original`` is Eq. 1 on the product's final and trap states, ``J`` Eq. 6 with the
product's energy ``J = max_c J_c``.
"""

from __future__ import annotations

import numpy as np

from ..automata.product import ProductFspa, StateVector
from ..product.dynamics import GameError
from .rewards import LetterTables, RewardParams

MONOLITHIC_TERMS = ("rho", "Jw", "phi")


class ProductTables(LetterTables):
    """:class:`~tltlc.game.rewards.FspaTables`' interface for a :class:`ProductFspa`."""

    def __init__(self, fspa: ProductFspa, trap_value: float, params: RewardParams,
                 terms: tuple[str, ...]):
        self.refuse(fspa, params, terms)
        self.fspa, self.params = fspa, params
        self.Q, self.k = fspa.num_codes, len(fspa.predicates)
        self.final = fspa.final_mask
        self.trap = fspa.trap_mask
        self.terminal = StateVector(lambda q: fspa.final_of(q) | fspa.trap_of(q), self.Q)
        self.trap_value = float(trap_value)
        self.K = (params.C, params.C)
        self.letter_weights = np.int64(1) << np.arange(self.k, dtype=np.int64)

    @staticmethod
    def refuse(fspa: ProductFspa, params: RewardParams, terms: tuple[str, ...]) -> None:
        """The one-line error for a reward that needs the monolithic automaton."""
        bad = [t for t in terms if t in MONOLITHIC_TERMS]
        if bad:
            raise GameError(f"the reward term {bad[0]} needs the monolithic automaton; this "
                            f"spec's automaton is decomposed into {len(fspa.components)} "
                            "components", hint="use original+togo (the default) or "
                            "original+J, or compile with --decompose never")
        if params.order:
            raise GameError("order needs the monolithic automaton's energy bounds; this "
                            "spec's automaton is decomposed", hint="leave order off")

    def next_state(self, q: np.ndarray, vals: np.ndarray) -> np.ndarray:
        """δ(q, x) for codes ``q[N]`` and predicate values ``vals[N, k]``."""
        return self.fspa.step_letters(q, self.letters(vals))

    def _J(self, q: np.ndarray) -> np.ndarray:
        J = self.fspa.energy_of(q)
        return np.where(np.isfinite(J), J, self.trap_value)

    def team_term(self, term: str, q: np.ndarray, qn: np.ndarray) -> np.ndarray:
        """``original`` (Eq. 1) or ``J`` (Eq. 6) of the transitions ``q -> qn``."""
        if term == "original":
            Ks, Kt = self.K
            fin, trap = self.fspa.final_of, self.fspa.trap_of
            return (Ks * (fin(qn) & ~fin(q)) - Kt * (trap(qn) & ~trap(q))).astype(np.float64)
        if term == "J":
            return self._J(q) - self._J(qn)
        raise GameError(f"the reward term {term} needs the monolithic automaton")
