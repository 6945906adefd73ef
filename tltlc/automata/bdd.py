"""A small reduced ordered BDD package, tuned for the compiler's needs.

Nodes are integers: 0 is false, 1 is true; every other node has a variable, a low (false)
and a high (true) child. Variables are ordered by their number: the compiler allocates the
atoms first and the (lazily discovered) obligation variables after them, so new variables
always go to the bottom of the order. All operations are memoized in the manager, which
lives for one compilation only.
"""

from __future__ import annotations

from collections.abc import Iterator

FALSE = 0
TRUE = 1
_TERMINAL_VAR = 1 << 60


class BDD:
    def __init__(self) -> None:
        self.var: list[int] = [_TERMINAL_VAR, _TERMINAL_VAR]
        self.lo: list[int] = [0, 1]
        self.hi: list[int] = [0, 1]
        self._unique: dict[tuple[int, int, int], int] = {}
        self._and: dict[tuple[int, int], int] = {}
        self._or: dict[tuple[int, int], int] = {}
        self._not: dict[int, int] = {}
        self._diff: dict[tuple[int, int], int] = {}
        self._ite: dict[tuple[int, int, int], int] = {}
        self.num_vars = 0

    def __len__(self) -> int:
        return len(self.var)

    # -- construction
    def new_var(self) -> int:
        v = self.num_vars
        self.num_vars += 1
        return v

    def mk(self, v: int, lo: int, hi: int) -> int:
        if lo == hi:
            return lo
        key = (v, lo, hi)
        node = self._unique.get(key)
        if node is None:
            node = len(self.var)
            self.var.append(v)
            self.lo.append(lo)
            self.hi.append(hi)
            self._unique[key] = node
        return node

    def literal(self, v: int, positive: bool = True) -> int:
        return self.mk(v, FALSE, TRUE) if positive else self.mk(v, TRUE, FALSE)

    # -- Boolean operations
    def neg(self, a: int) -> int:
        if a <= 1:
            return 1 - a
        r = self._not.get(a)
        if r is None:
            r = self.mk(self.var[a], self.neg(self.lo[a]), self.neg(self.hi[a]))
            self._not[a] = r
        return r

    def and_(self, a: int, b: int) -> int:
        if a == FALSE or b == FALSE:
            return FALSE
        if a == TRUE:
            return b
        if b == TRUE or a == b:
            return a
        if a > b:
            a, b = b, a
        key = (a, b)
        r = self._and.get(key)
        if r is not None:
            return r
        va, vb = self.var[a], self.var[b]
        if va == vb:
            r = self.mk(va, self.and_(self.lo[a], self.lo[b]), self.and_(self.hi[a], self.hi[b]))
        elif va < vb:
            r = self.mk(va, self.and_(self.lo[a], b), self.and_(self.hi[a], b))
        else:
            r = self.mk(vb, self.and_(a, self.lo[b]), self.and_(a, self.hi[b]))
        self._and[key] = r
        return r

    def or_(self, a: int, b: int) -> int:
        if a == TRUE or b == TRUE:
            return TRUE
        if a == FALSE:
            return b
        if b == FALSE or a == b:
            return a
        if a > b:
            a, b = b, a
        key = (a, b)
        r = self._or.get(key)
        if r is not None:
            return r
        va, vb = self.var[a], self.var[b]
        if va == vb:
            r = self.mk(va, self.or_(self.lo[a], self.lo[b]), self.or_(self.hi[a], self.hi[b]))
        elif va < vb:
            r = self.mk(va, self.or_(self.lo[a], b), self.or_(self.hi[a], b))
        else:
            r = self.mk(vb, self.or_(a, self.lo[b]), self.or_(a, self.hi[b]))
        self._or[key] = r
        return r

    def diff(self, a: int, b: int) -> int:
        """``a & !b``, without building ``!b``."""
        if a == FALSE or b == TRUE or a == b:
            return FALSE
        if b == FALSE:
            return a
        if a == TRUE:
            return self.neg(b)
        key = (a, b)
        r = self._diff.get(key)
        if r is not None:
            return r
        var = self.var
        va, vb = var[a], var[b]
        if va == vb:
            r = self.mk(va, self.diff(self.lo[a], self.lo[b]), self.diff(self.hi[a], self.hi[b]))
        elif va < vb:
            r = self.mk(va, self.diff(self.lo[a], b), self.diff(self.hi[a], b))
        else:
            r = self.mk(vb, self.diff(a, self.lo[b]), self.diff(a, self.hi[b]))
        self._diff[key] = r
        return r

    def ite(self, f: int, g: int, h: int) -> int:
        if f == TRUE:
            return g
        if f == FALSE:
            return h
        if g == h:
            return g
        if g == TRUE and h == FALSE:
            return f
        if g == FALSE and h == TRUE:
            return self.neg(f)
        if g == TRUE:
            return self.or_(f, h)
        if g == FALSE:
            return self.and_(self.neg(f), h)
        if h == FALSE:
            return self.and_(f, g)
        if h == TRUE:
            return self.or_(self.neg(f), g)
        key = (f, g, h)
        r = self._ite.get(key)
        if r is not None:
            return r
        v = min(self.var[f], self.var[g], self.var[h])
        f0, f1 = self._cof(f, v)
        g0, g1 = self._cof(g, v)
        h0, h1 = self._cof(h, v)
        r = self.mk(v, self.ite(f0, g0, h0), self.ite(f1, g1, h1))
        self._ite[key] = r
        return r

    def _cof(self, a: int, v: int) -> tuple[int, int]:
        if self.var[a] == v:
            return self.lo[a], self.hi[a]
        return a, a

    def restrict(self, f: int, v: int, value: bool, memo: dict[int, int] | None = None) -> int:
        """The cofactor ``f[v := value]``."""
        if f <= 1 or self.var[f] > v:
            return f
        if self.var[f] == v:
            return self.hi[f] if value else self.lo[f]
        if memo is None:
            memo = {}
        r = memo.get(f)
        if r is None:
            r = self.mk(
                self.var[f],
                self.restrict(self.lo[f], v, value, memo),
                self.restrict(self.hi[f], v, value, memo),
            )
            memo[f] = r
        return r

    def implies(self, a: int, b: int) -> bool:
        """Whether ``a -> b`` is valid."""
        return self.and_(a, self.neg(b)) == FALSE

    def cube(self, literals: dict[int, bool]) -> int:
        r = TRUE
        for v in sorted(literals, reverse=True):
            r = self.mk(v, FALSE, r) if literals[v] else self.mk(v, r, FALSE)
        return r

    def support(self, a: int) -> set[int]:
        out: set[int] = set()
        seen: set[int] = set()
        stack = [a]
        while stack:
            n = stack.pop()
            if n <= 1 or n in seen:
                continue
            seen.add(n)
            out.add(self.var[n])
            stack.append(self.lo[n])
            stack.append(self.hi[n])
        return out

    def evaluate(self, a: int, assignment: dict[int, bool]) -> bool:
        """Value of ``a``; variables missing from ``assignment`` count as false."""
        while a > 1:
            a = self.hi[a] if assignment.get(self.var[a], False) else self.lo[a]
        return a == TRUE

    def paths(self, a: int) -> Iterator[dict[int, bool]]:
        """The cubes of the disjoint-path cover of ``a`` (one per path to true)."""
        if a == FALSE:
            return
        if a == TRUE:
            yield {}
            return
        v = self.var[a]
        for c in self.paths(self.lo[a]):
            c[v] = False
            yield c
        for c in self.paths(self.hi[a]):
            c[v] = True
            yield c
