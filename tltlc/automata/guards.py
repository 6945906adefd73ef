"""Edge guards: BDDs over the atoms, printed as irredundant DNFs of prime implicants.

``prime_cover`` starts from the Minato-Morreale irredundant sum of products of the BDD,
expands every cube to a prime implicant (dropping literals while the cube still implies the
guard) and then drops every cube covered by the others. Cubes and literals are put in a
fixed order, so the same BDD always prints the same text.
"""

from __future__ import annotations

from .bdd import BDD, FALSE, TRUE

Cube = dict[int, bool]


def _isop(b: BDD, lower: int, upper: int, memo: dict) -> tuple[list[Cube], int]:
    if lower == FALSE:
        return [], FALSE
    if upper == TRUE:
        return [{}], TRUE
    key = (lower, upper)
    hit = memo.get(key)
    if hit is not None:
        return [dict(c) for c in hit[0]], hit[1]
    v = min(b.var[lower], b.var[upper])
    l0, l1 = b._cof(lower, v)
    u0, u1 = b._cof(upper, v)
    c0, f0 = _isop(b, b.and_(l0, b.neg(u1)), u0, memo)
    c1, f1 = _isop(b, b.and_(l1, b.neg(u0)), u1, memo)
    rest = b.or_(b.and_(l0, b.neg(f0)), b.and_(l1, b.neg(f1)))
    cs, fs = _isop(b, rest, b.and_(u0, u1), memo)
    cover = [{**c, v: False} for c in c0] + [{**c, v: True} for c in c1] + cs
    func = b.or_(b.or_(b.and_(b.literal(v, False), f0), b.and_(b.literal(v, True), f1)), fs)
    memo[key] = ([dict(c) for c in cover], func)
    return cover, func


def cube_key(c: Cube) -> tuple:
    return (len(c), tuple((v, not c[v]) for v in sorted(c)))


def prime_cover(b: BDD, f: int) -> list[Cube]:
    """An irredundant cover of ``f`` by prime implicants, in canonical order."""
    if f == FALSE:
        return []
    if f == TRUE:
        return [{}]
    cover, _ = _isop(b, f, f, {})
    primes: list[Cube] = []
    for c in cover:
        c = dict(c)
        for v in sorted(c):
            trial = {u: p for u, p in c.items() if u != v}
            if b.implies(b.cube(trial), f):
                c = trial
        if c not in primes:
            primes.append(c)
    primes.sort(key=cube_key)
    # drop cubes covered by the others, longest first
    keep = list(primes)
    for c in sorted(primes, key=cube_key, reverse=True):
        others = FALSE
        for d in keep:
            if d is not c:
                others = b.or_(others, b.cube(d))
        if b.implies(b.cube(c), others):
            keep = [d for d in keep if d is not c]
    return keep


def literal_text(name: str, positive: bool, is_comparison: bool) -> str:
    if positive:
        return name
    return f"!({name})" if is_comparison else f"!{name}"


def guard_text(cover: list[Cube], names: list[str], comparison: list[bool]) -> str:
    """ASCII text of a DNF; parseable by the formula parser."""
    if not cover:
        return "false"
    if cover == [{}]:
        return "true"
    terms = [" & ".join(literal_text(names[v], c[v], comparison[v]) for v in sorted(c))
             for c in cover]
    return " | ".join(terms)
