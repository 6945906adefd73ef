"""Negation normal form of TLTL formulas, hash-consed into integer ids.

Node kinds (``NNF.kind[i]``): TRUE, FALSE, LIT (atom index, polarity), AND/OR (sorted tuple
of distinct children), X (strong next), N (weak next), F, G, U (until) and R (release).
``a T b`` becomes ``F(a & X F b)``, ``a W b`` becomes ``(a U b) | G a``, ``a xor b`` becomes
``!(a <-> b)``, ``WX`` is N and ``R`` is R; negation is pushed to the atoms with the LTLf
dualities ``!X a = N !a``, ``!F a = G !a``, ``!(a U b) = !a R !b``.
"""

from __future__ import annotations

from ..logic import syntax as S

TRUE, FALSE, LIT, AND, OR, X, N, F, G, U, R = range(11)


class NNF:
    def __init__(self, atom_index: dict[S.Predicate, int]):
        self.atom_index = atom_index
        self.kind: list[int] = []
        self.args: list[tuple] = []
        self._ids: dict[tuple, int] = {}
        self.true = self._node(TRUE, ())
        self.false = self._node(FALSE, ())
        self._memo: dict[tuple[S.Formula, bool], int] = {}

    def _node(self, kind: int, args: tuple) -> int:
        key = (kind, args)
        i = self._ids.get(key)
        if i is None:
            i = len(self.kind)
            self.kind.append(kind)
            self.args.append(args)
            self._ids[key] = i
        return i

    # -- smart constructors (only LTLf-valid simplifications)
    def lit(self, atom: int, positive: bool) -> int:
        return self._node(LIT, (atom, positive))

    def conj(self, items: list[int]) -> int:
        out: set[int] = set()
        for i in items:
            if i == self.false:
                return self.false
            if i == self.true:
                continue
            if self.kind[i] == AND:
                out.update(self.args[i])
            else:
                out.add(i)
        if not out:
            return self.true
        if len(out) == 1:
            return next(iter(out))
        return self._node(AND, tuple(sorted(out)))

    def disj(self, items: list[int]) -> int:
        out: set[int] = set()
        for i in items:
            if i == self.true:
                return self.true
            if i == self.false:
                continue
            if self.kind[i] == OR:
                out.update(self.args[i])
            else:
                out.add(i)
        if not out:
            return self.false
        if len(out) == 1:
            return next(iter(out))
        return self._node(OR, tuple(sorted(out)))

    def next_(self, a: int, strong: bool) -> int:
        if strong and a == self.false:
            return self.false
        if not strong and a == self.true:
            return self.true
        return self._node(X if strong else N, (a,))

    def eventually(self, a: int) -> int:
        if a in (self.true, self.false) or self.kind[a] == F:
            return a
        return self._node(F, (a,))

    def always(self, a: int) -> int:
        if a in (self.true, self.false) or self.kind[a] == G:
            return a
        return self._node(G, (a,))

    def until(self, a: int, b: int) -> int:
        if b in (self.true, self.false) or a == self.false:
            return b
        if a == self.true:
            return self.eventually(b)
        return self._node(U, (a, b))

    def release(self, a: int, b: int) -> int:
        if b in (self.true, self.false) or a == self.true:
            return b
        if a == self.false:
            return self.always(b)
        return self._node(R, (a, b))

    # -- translation
    def of(self, f: S.Formula, positive: bool = True) -> int:
        key = (f, positive)
        r = self._memo.get(key)
        if r is None:
            r = self._of(f, positive)
            self._memo[key] = r
        return r

    def _of(self, f: S.Formula, pos: bool) -> int:
        if isinstance(f, S.Const):
            return self.true if f.value == pos else self.false
        if isinstance(f, (S.Atom, S.Compare)):
            return self.lit(self.atom_index[f], pos)
        if isinstance(f, S.Not):
            return self.of(f.operand, not pos)
        if isinstance(f, (S.And, S.Or)):
            parts = [self.of(f.left, pos), self.of(f.right, pos)]
            return self.conj(parts) if isinstance(f, S.And) == pos else self.disj(parts)
        if isinstance(f, S.Implies):
            if pos:
                return self.disj([self.of(f.left, False), self.of(f.right, True)])
            return self.conj([self.of(f.left, True), self.of(f.right, False)])
        if isinstance(f, (S.Iff, S.Xor)):
            a, na = self.of(f.left, True), self.of(f.left, False)
            b, nb = self.of(f.right, True), self.of(f.right, False)
            if pos == isinstance(f, S.Iff):
                return self.conj([self.disj([na, b]), self.disj([a, nb])])
            return self.disj([self.conj([a, nb]), self.conj([na, b])])
        if isinstance(f, S.Next):
            return self.next_(self.of(f.operand, pos), strong=pos)
        if isinstance(f, S.WeakNext):
            return self.next_(self.of(f.operand, pos), strong=not pos)
        if isinstance(f, (S.Eventually, S.Always)):
            a = self.of(f.operand, pos)
            return self.eventually(a) if isinstance(f, S.Eventually) == pos else self.always(a)
        if isinstance(f, S.Until):
            a, b = self.of(f.left, pos), self.of(f.right, pos)
            return self.until(a, b) if pos else self.release(a, b)
        if isinstance(f, S.Release):
            a, b = self.of(f.left, pos), self.of(f.right, pos)
            return self.release(a, b) if pos else self.until(a, b)
        if isinstance(f, S.WeakUntil):
            a, b = self.of(f.left, pos), self.of(f.right, pos)
            if pos:  # (a U b) | G a
                return self.disj([self.until(a, b), self.always(a)])
            # !a R !b & F !a
            return self.conj([self.release(a, b), self.eventually(a)])
        if isinstance(f, S.Then):
            if pos:  # F(a & X F b)
                a, b = self.of(f.left, True), self.of(f.right, True)
                return self.eventually(self.conj([a, self.next_(self.eventually(b), True)]))
            # G(!a | N G !b)
            a, b = self.of(f.left, False), self.of(f.right, False)
            return self.always(self.disj([a, self.next_(self.always(b), False)]))
        raise TypeError(f"not a formula: {f!r}")  # pragma: no cover


def empty_trace_value(f: S.Formula) -> bool:
    """Truth on the empty trace, as MONA's ltlf2dfa encoding decides it (docs/semantics.md):
    atoms are false, ``X``/``F``/``U``/``T`` false, ``G``/``WX``/``R``/``W`` true, and the
    Boolean connectives as usual. Computed on the formula as written, since NNF
    simplifications such as ``F true = true`` hold only on non-empty traces."""
    if isinstance(f, S.Const):
        return f.value
    if isinstance(f, (S.Atom, S.Compare, S.Next, S.Eventually, S.Until, S.Then)):
        return False
    if isinstance(f, (S.Always, S.WeakNext, S.Release, S.WeakUntil)):
        return True
    if isinstance(f, S.Not):
        return not empty_trace_value(f.operand)
    a, b = empty_trace_value(f.left), empty_trace_value(f.right)  # type: ignore[union-attr]
    if isinstance(f, S.And):
        return a and b
    if isinstance(f, S.Or):
        return a or b
    if isinstance(f, S.Implies):
        return (not a) or b
    if isinstance(f, S.Xor):
        return a != b
    return a == b  # Iff


class Implication:
    """Sound syntactic implication between NNF formulas (after Somenzi and Bloem, 2000),
    checked on a non-empty suffix. ``implies(a, b)`` true means a ⇒ b is LTLf-valid; false
    means only that the rules could not show it."""

    def __init__(self, nnf: NNF):
        self.n = nnf
        self._memo: dict[tuple[int, int], bool] = {}

    def implies(self, f: int, g: int) -> bool:
        if f == g:
            return True
        key = (f, g)
        r = self._memo.get(key)
        if r is None:
            self._memo[key] = False  # cycle guard; the rules are well-founded anyway
            r = self._implies(f, g)
            self._memo[key] = r
        return r

    def _implies(self, f: int, g: int) -> bool:
        n = self.n
        kf, af = n.kind[f], n.args[f]
        kg, ag = n.kind[g], n.args[g]
        if kg == TRUE or kf == FALSE:
            return True
        if kf == OR:
            return all(self.implies(x, g) for x in af)
        if kg == AND:
            return all(self.implies(f, y) for y in ag)
        if kg == OR and any(self.implies(f, y) for y in ag):
            return True
        if kf == AND and any(self.implies(x, g) for x in af):
            return True
        # G a => a and a R c => c on a non-empty suffix
        if kf == G and self.implies(af[0], g):
            return True
        if kf == R and self.implies(af[1], g):
            return True
        if kg == F:
            b = ag[0]
            if self.implies(f, b):
                return True
            if kf in (F, X) and self.implies(af[0], g if kf == X else b):
                return True
            if kf == U and self.implies(af[1], b):
                return True
        elif kg == U:
            a, b = ag
            if self.implies(f, b):
                return True
            if kf == U and self.implies(af[0], a) and self.implies(af[1], b):
                return True
        elif kg == G:
            if kf == G and self.implies(af[0], ag[0]):
                return True
        elif kg == R:
            a, b = ag
            if self.implies(f, a) and self.implies(f, b):
                return True
            if kf == G and self.implies(af[0], b):
                return True
            if kf == R and self.implies(af[0], a) and self.implies(af[1], b):
                return True
        elif kg == X:
            if kf == X and self.implies(af[0], ag[0]):
                return True
        elif kg == N:
            if kf in (X, N) and self.implies(af[0], ag[0]):
                return True
        return False
