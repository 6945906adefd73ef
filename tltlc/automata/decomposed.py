"""What the commands say and write about a decomposed automaton (a
:class:`~tltlc.automata.product.ProductFspa`): the compile summary's line, ``energy.json``
version 2 (per-component J tables and the rule), whether the product's language is empty,
and the one-line refusal of the commands that need one automaton (``plan``, ``check``,
``compile --format hoa``). The product itself is :mod:`tltlc.automata.product`; its
``fspa.json`` (version 3) is :mod:`tltlc.automata.serialize`. docs/semantics.md,
"Decomposed automata"; docs/formats.md.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..errors import TltlcError
from .fspa import Fspa, satisfiable

if TYPE_CHECKING:
    from .product import ProductFspa

ENERGY_PRODUCT_VERSION = 2   # energy.json of a product (version 1: one automaton, unchanged)
ENERGY_RULE = "max"
#: the lengths walked by :func:`product_satisfiable` before it answers "unknown" (None)
MAX_LENGTHS = 100_000


def is_product(fspa: object) -> bool:
    """Is ``fspa`` a decomposed automaton (not one :class:`~tltlc.automata.fspa.Fspa`)?"""
    return not isinstance(fspa, Fspa)


def describe(fspa: Fspa | ProductFspa) -> str:
    """One line: ``one automaton, 12 states`` or ``3 components of 42, 42, 2 states
    (product 3528 codes), never multiplied out``."""
    if isinstance(fspa, Fspa):
        return f"one automaton, {fspa.num_states} states"
    sizes = ", ".join(str(c.num_states) for c in fspa.components)
    return (f"{len(fspa.components)} components of {sizes} states (product "
            f"{fspa.num_codes} codes), never multiplied out")


def _num(x: float) -> int | float:
    return int(x) if float(x).is_integer() else float(x)


def product_energy_json(prod: ProductFspa, fspa_sha256: str, trap_value: float) -> dict:
    """``energy.json`` version 2: each component's J table (unit weights) and the rule
    ``J(q) = max_c J_c(q_c)`` (``null`` where some ``J_c`` is), ``trap_value`` the
    product's (1 + the largest finite J any code has)."""
    comps = []
    for en in prod.energies:
        comps.append({
            "J": {str(q): (None if v is None else _num(v)) for q, v in sorted(en.J.items())},
            "trap_value": _num(en.trap_value),
        })
    return {
        "format": "tltlc.energy",
        "version": ENERGY_PRODUCT_VERSION,
        "fspa_sha256": fspa_sha256,
        "weights": {"default": 1, "edges": []},
        "rule": ENERGY_RULE,
        "components": comps,
        "trap_value": _num(trap_value),
    }


def product_satisfiable(prod: ProductFspa) -> bool | None:
    """Does some non-empty trace satisfy every component? False where a component alone
    accepts nothing. Where the components read disjoint predicates (the groups of
    :func:`~tltlc.automata.product.atom_groups`), a trace of length ``n`` satisfies them all
    iff each accepts some trace of length ``n`` (each chooses its own columns), so the sets
    of states each reaches in exactly ``n`` letters are walked together, ``n = 1, 2, ...``,
    until some ``n`` has a final state in every component (True) or the tuple of sets
    repeats (False). None: components that share predicates (a group past ``GROUP_MAX``),
    or no answer within :data:`MAX_LENGTHS` lengths."""
    if not all(satisfiable(c) for c in prod.components):
        return False
    cols = [set(c) for c in prod.columns]
    if sum(len(c) for c in cols) != len(set().union(*cols)):
        return None
    succ = [[sorted(set(c.diagram.successors(q))) for q in range(c.num_states)]
            for c in prod.components]
    finals = [frozenset(c.finals) for c in prod.components]
    now = tuple(frozenset([c.initial]) for c in prod.components)
    seen = set()
    for _ in range(MAX_LENGTHS):
        now = tuple(frozenset(t for q in s for t in succ[k][q]) for k, s in enumerate(now))
        if all(s & f for s, f in zip(now, finals, strict=True)):
            return True
        if now in seen:
            return False
        seen.add(now)
    return None


def refuse_product(fspa: Fspa | ProductFspa, what: str, spec_path: str) -> Fspa:
    """``fspa`` where it is one automaton; else the one-line error of a command that needs
    one (``what``: e.g. ``plan searches the monolithic automaton``)."""
    if isinstance(fspa, Fspa):
        return fspa
    raise TltlcError(f"{spec_path}: {what}: the spec's {len(fspa.components)} components "
                     f"multiply out to {fspa.num_codes} product states",
                     hint="write --decompose never to try it")
