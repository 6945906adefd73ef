"""The one automaton table (tltlc.automata.tables.CubeTable) against the guards themselves.

The oracle is the edge-by-edge reading of the DNF guards (``Edge.holds`` on a valuation),
which shares no code with the table's bitmask evaluation. On random formulas over up to 6
atoms and on the paper's specs: δ for every letter (``delta``), row by row (``step``), as
``Fspa.step`` uses it, and with extra columns (a world search's letters).
"""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import pytest

import tltlc
from tests.oracles.formulas import random_formula
from tltlc.automata.tables import CubeTable

ROOT = Path(__file__).resolve().parent.parent


def _naive_delta(fspa, letters: list[dict[str, bool]]) -> np.ndarray:
    out = np.full((fspa.num_states, len(letters)), -1, dtype=np.int64)
    for q in range(fspa.num_states):
        for j, val in enumerate(letters):
            hits = [e.target for e in fspa.outgoing(q) if e.holds(val)]
            assert len(hits) == 1, (q, val, hits)   # deterministic and complete
            out[q, j] = hits[0]
    return out


def _automata() -> list:
    rng = random.Random(20261215)
    out = []
    for _ in range(40):
        text, _ = random_formula(rng, ["a", "b", "c", "d", "e", "f"][: rng.randint(1, 6)], 4)
        out.append(tltlc.compile_formula(tltlc.parse_formula(text)))
    for spec in sorted(ROOT.glob("specs/*/*.tltl")):
        out.append(tltlc.compile_formula(tltlc.parse_spec(spec.read_text()).formula))
    return out


AUTOMATA = _automata()


@pytest.mark.parametrize("k", range(len(AUTOMATA)))
def test_delta_and_step_match_the_guards(k: int) -> None:
    fspa = AUTOMATA[k]
    t = CubeTable(fspa)
    n = len(fspa.predicates)
    rng = np.random.default_rng(k)
    codes = t.all_letters() if n <= 10 else rng.integers(0, 1 << n, 1024)
    letters = [{p: bool(x >> j & 1) for j, p in enumerate(fspa.predicates)} for x in codes]
    want = _naive_delta(fspa, letters)
    assert np.array_equal(t.delta(codes), want)
    q = rng.integers(0, fspa.num_states, len(codes))
    assert np.array_equal(t.step(q, codes), want[q, np.arange(len(codes))])
    for j in range(0, len(codes), max(1, len(codes) // 16)):
        assert fspa.step(int(q[j]), letters[j]) == want[q[j], j]


def test_extra_columns_and_missing_ones() -> None:
    fspa = tltlc.compile_formula(tltlc.parse_formula("F(a & X b)"))
    names = ["z", "b", "y", "a"]           # a world search's order, with atoms it does not read
    t = CubeTable(fspa, names)
    truth = np.array([[z, b, y, a] for z in (0, 1) for b in (0, 1) for y in (0, 1)
                      for a in (0, 1)], dtype=bool)
    own = CubeTable(fspa)
    own_codes = own.codes(truth[:, [3, 1]])   # the same letters over (a, b)
    assert np.array_equal(t.delta(t.codes(truth)), own.delta(own_codes))
    with pytest.raises(KeyError):
        CubeTable(fspa, ["a"])


def test_exit_literals_are_the_letters_that_leave_without_the_trap() -> None:
    """A letter meets one of q's exit cubes iff the guards send q elsewhere, not to the
    trap (D_q of r_rho), checked on every letter of the paper's specs."""
    for spec in sorted(ROOT.glob("specs/paper/*.tltl")):
        fspa = tltlc.compile_formula(tltlc.parse_spec(spec.read_text()).formula)
        t = CubeTable(fspa)
        codes = t.all_letters()
        letters = [{p: bool(x >> j & 1) for j, p in enumerate(fspa.predicates)} for x in codes]
        want = _naive_delta(fspa, letters)
        for q in range(fspa.num_states):
            cubes = t.exit_literals(q)
            for j, x in enumerate(codes):
                meets = any(all(bool(x >> c & 1) == v for c, v in cube) for cube in cubes)
                assert meets == (want[q, j] not in (q, fspa.trap)), (spec.name, q, int(x))
