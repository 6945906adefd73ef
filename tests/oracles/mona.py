"""Independent LTLf -> DFA oracle: MONA, driven through the ltlf2dfa 2.0.0 package.

This module is used by the tests only; nothing in ``tltlc`` may import it.

How a formula becomes an :class:`ExplicitDFA`:

1. The formula text (in *ltlf2dfa* syntax, see :mod:`tests.oracles.formulas`) is
   parsed with ``ltlf2dfa.parser.ltlf.LTLfParser``.
2. The MONA program is built with ``ltlf2dfa.base.MonaProgram``, i.e. exactly the
   program that ``formula.to_dfa(mona_dfa_out=True)`` would write.  We do not call
   ``to_dfa`` itself: it writes the program to a fixed file inside the installed
   package (``site-packages/ltlf2dfa/automa.mona``, racy when tests run in
   parallel) and starts MONA with ``shell=True``.  Instead MONA is run here as
   ``mona -q -u -w prog.mona`` -- the same flags ltlf2dfa uses -- with a list argv
   inside a private temporary directory.
3. MONA's textual DFA is parsed (see :func:`parse_mona_output`).

MONA's pre-initial state.  MONA's automaton for the program always starts in its
state 0, whose only transitions (guard all don't-cares) go to one state -- state 1
in every non-trivial case.  That first letter is MONA's internal encoding, not a
trace position.  ltlf2dfa's DOT conversion (``ltlf2dfa.ltlf2dfa.parse_mona``)
drops every transition leaving state 0, draws ``init -> 1`` and keeps MONA's
accepting set and state numbers unchanged.  We do the same, but instead of
assuming "1" we follow state 0's mandatory transition: its target is
:attr:`ExplicitDFA.initial`.  From there, letter *i* read corresponds to trace
position *i*, so for a non-empty trace ``x_0 .. x_n`` the formula holds iff the
state reached after reading ``x_0 .. x_n`` is in :attr:`ExplicitDFA.accepting`;
and :attr:`ExplicitDFA.initial_accepts_empty` (``initial in accepting``) is
MONA's verdict on the empty trace.

The only case where the target of state 0 is state 0 itself is an unsatisfiable
formula: MONA then prints a 1-state automaton (state 0, a non-accepting
self-loop), and ltlf2dfa substitutes a fixed 1-state "UNSAT" DOT.  State ids are
MONA's own numbers (as in ltlf2dfa's DOT); treat them as opaque.
"""

from __future__ import annotations

import functools
import itertools
import re
import shutil
import subprocess  # nosec B404 - fixed argv, no shell
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = [
    "ExplicitDFA",
    "MonaError",
    "Transition",
    "mona_available",
    "mona_dfa",
    "mona_program",
    "parse_mona_output",
    "run_mona",
]

#: MONA flags, identical to those ltlf2dfa's ``invoke_mona`` uses.
MONA_FLAGS: tuple[str, ...] = ("-q", "-u", "-w")

_DEFAULT_TIMEOUT_S = 30.0


class MonaError(RuntimeError):
    """MONA failed, timed out, or printed something this module cannot read."""


@dataclass(frozen=True)
class Transition:
    """One MONA transition line ``State src: guard -> state dst``.

    ``guard[i]`` constrains ``ExplicitDFA.atoms[i]``: ``True``/``False`` for MONA's
    ``1``/``0``, ``None`` for ``X`` (don't care) and for atoms MONA did not list
    among the free variables (it does not constrain those at all).
    """

    src: int
    guard: tuple[bool | None, ...]
    dst: int

    def matches(self, bits: Sequence[bool]) -> bool:
        """Whether the letter ``bits`` (aligned with ``atoms``) satisfies the guard."""
        return all(g is None or g == b for g, b in zip(self.guard, bits, strict=True))


@dataclass(frozen=True)
class ExplicitDFA:
    """A complete DFA over the alphabet ``2^atoms``, as MONA computed it.

    Attributes:
        atoms: lower-case atom names, in the order ltlf2dfa declares them to MONA
            (first occurrence in the formula); atoms that MONA dropped from its
            free variables are kept here and are simply unconstrained.
        initial: the state reached by MONA's mandatory first transition out of its
            internal pre-initial state 0 (ltlf2dfa's DOT calls it ``1``).
        accepting: MONA's accepting states.
        transitions: every MONA transition line except those leaving the
            pre-initial state 0 (unless 0 is also ``initial``: the unsat case).
        num_states: number of states of the DFA *as ltlf2dfa presents it* (its
            DOT): the states reachable from ``initial``; MONA's pre-initial state
            0 is not counted unless it is reachable from ``initial`` (which only
            happens for the 1-state unsatisfiable automaton, whose count is 1,
            as in ltlf2dfa's ``UNSAT_DOT``).  Equals MONA's "Automaton has N
            states" minus one otherwise.
        mona_output: MONA's raw stdout, for debugging.

    Reading a non-empty trace ``x_0 .. x_n`` from ``initial`` with :meth:`step`
    and testing membership in ``accepting`` gives LTLf acceptance.
    """

    atoms: tuple[str, ...]
    initial: int
    accepting: frozenset[int]
    transitions: tuple[Transition, ...]
    num_states: int
    mona_output: str = ""

    @property
    def initial_accepts_empty(self) -> bool:
        """MONA's verdict on the empty trace (standard LTLf has no empty trace)."""
        return self.initial in self.accepting

    @functools.cached_property
    def _by_state(self) -> Mapping[int, tuple[Transition, ...]]:
        table: dict[int, list[Transition]] = {}
        for t in self.transitions:
            table.setdefault(t.src, []).append(t)
        return {s: tuple(ts) for s, ts in table.items()}

    def is_accepting(self, state: int) -> bool:
        """Whether ``state`` is accepting."""
        return state in self.accepting

    def step(self, state: int, valuation: Mapping[str, bool]) -> int:
        """Successor of ``state`` on the letter ``valuation``.

        ``valuation`` must give a value to every atom in :attr:`atoms`; other keys
        are ignored (so traces over a larger alphabet can be read).
        """
        bits = tuple(bool(valuation[a]) for a in self.atoms)
        return self.step_bits(state, bits)

    def step_bits(self, state: int, bits: Sequence[bool]) -> int:
        """Successor of ``state`` on the letter ``bits`` (aligned with ``atoms``)."""
        for t in self._by_state.get(state, ()):
            if t.matches(bits):
                return t.dst
        raise MonaError(f"no MONA transition from state {state} on {tuple(bits)}")

    def run(self, trace: Sequence[Mapping[str, bool]]) -> int:
        """The state reached from :attr:`initial` after reading ``trace``."""
        state = self.initial
        for valuation in trace:
            state = self.step(state, valuation)
        return state

    def accepts(self, trace: Sequence[Mapping[str, bool]]) -> bool:
        """Whether MONA accepts ``trace`` (the empty trace included)."""
        return self.run(trace) in self.accepting

    def states(self) -> frozenset[int]:
        """The states reachable from :attr:`initial` (``len`` is ``num_states``)."""
        return _reachable(self.initial, self._by_state)

    def delta(self) -> dict[tuple[int, tuple[bool, ...]], int]:
        """The full transition table over reachable states and all ``2^|atoms|`` letters."""
        letters = list(itertools.product((False, True), repeat=len(self.atoms)))
        return {
            (s, bits): self.step_bits(s, bits)
            for s in sorted(self.states())
            for bits in letters
        }


def mona_available() -> tuple[bool, str]:
    """Whether the oracle can run: ``mona`` on ``PATH`` and ``ltlf2dfa`` importable.

    Returns ``(True, "")`` or ``(False, reason)`` with a human-readable reason.
    """
    if shutil.which("mona") is None:
        return False, "the `mona` executable is not on PATH (apt-get install mona)"
    try:
        import ltlf2dfa.base
        import ltlf2dfa.parser.ltlf  # noqa: F401
    except (ImportError, OSError) as exc:
        return False, f"cannot import ltlf2dfa: {type(exc).__name__}: {exc}"
    try:
        proc = subprocess.run(  # nosec B603 - fixed argv
            ["mona"], capture_output=True, text=True, timeout=10, check=False
        )
    except (OSError, subprocess.SubprocessError) as exc:
        return False, f"cannot execute `mona`: {exc}"
    if "MONA" not in proc.stdout + proc.stderr:
        return False, "`mona` on PATH does not look like the MONA tool"
    return True, ""


@functools.cache
def _ltlf_parser() -> Any:
    """The ltlf2dfa LTLf parser, built once (building the Lark parser is slow)."""
    from ltlf2dfa.parser.ltlf import LTLfParser

    return LTLfParser()


def _parse_formula(text: str) -> Any:
    return _ltlf_parser()(text)


def _formula_atoms(formula: Any) -> tuple[str, ...]:
    """Atom names of a parsed ltlf2dfa formula, deduplicated, first occurrence first."""
    return tuple(dict.fromkeys(str(a) for a in formula.find_labels()))


def mona_program(ltlf2dfa_formula_text: str) -> str:
    """The MONA program ltlf2dfa generates for the formula (what ``to_dfa`` would run)."""
    from ltlf2dfa.base import MonaProgram

    return str(MonaProgram(_parse_formula(ltlf2dfa_formula_text)).mona_program())


def run_mona(program: str, timeout_s: float = _DEFAULT_TIMEOUT_S) -> str:
    """Run ``mona -q -u -w`` on ``program`` in a private temporary directory; return stdout."""
    with tempfile.TemporaryDirectory(prefix="tltlc-mona-") as tmp:
        path = Path(tmp) / "formula.mona"
        path.write_text(program, encoding="utf-8")
        try:
            proc = subprocess.run(  # nosec B603 - fixed argv, no shell
                ["mona", *MONA_FLAGS, str(path)],
                capture_output=True,
                text=True,
                timeout=timeout_s,
                check=False,
                cwd=tmp,
            )
        except subprocess.TimeoutExpired as exc:
            raise MonaError(f"MONA timed out after {timeout_s}s") from exc
    if (
        proc.returncode != 0
        or "DFA for formula with free variables:" not in proc.stdout
    ):
        raise MonaError(
            f"MONA failed (exit {proc.returncode}):\n{proc.stderr.strip()}\n{proc.stdout.strip()}\n"
            f"program:\n{program}"
        )
    return proc.stdout


_FREE_VARS_RE = re.compile(r"^DFA for formula with free variables:(.*)$", re.MULTILINE)
_INITIAL_RE = re.compile(r"^Initial state:\s*(\d+)\s*$", re.MULTILINE)
_ACCEPTING_RE = re.compile(r"^Accepting states:(.*)$", re.MULTILINE)
_NUM_STATES_RE = re.compile(r"^Automaton has (\d+) states?\b", re.MULTILINE)
_TRANSITION_RE = re.compile(r"^State (\d+):\s*([01X]*)\s*->\s*state (\d+)\s*$")


def _one(pattern: re.Pattern[str], text: str, what: str) -> str:
    match = pattern.search(text)
    if match is None:
        raise MonaError(f"MONA output has no {what!r} line:\n{text}")
    return match.group(1)


def _reachable(
    start: int, by_state: Mapping[int, Sequence[Transition]]
) -> frozenset[int]:
    seen = {start}
    stack = [start]
    while stack:
        for t in by_state.get(stack.pop(), ()):
            if t.dst not in seen:
                seen.add(t.dst)
                stack.append(t.dst)
    return frozenset(seen)


def _iter_transitions(text: str) -> Iterator[tuple[int, str, int]]:
    lines = text.splitlines()
    try:
        start = lines.index("Transitions:") + 1
    except ValueError as exc:
        raise MonaError(f"MONA output has no 'Transitions:' section:\n{text}") from exc
    for line in lines[start:]:
        match = _TRANSITION_RE.match(line)
        if match is None:
            if line.startswith("State "):
                raise MonaError(f"unreadable MONA transition line {line!r}")
            break  # end of the section (e.g. "A counter-example of least length ...")
        yield int(match.group(1)), match.group(2), int(match.group(3))


def parse_mona_output(text: str, atoms: Sequence[str] = ()) -> ExplicitDFA:
    """Parse MONA's ``-w`` textual DFA into an :class:`ExplicitDFA`.

    ``atoms`` are the formula's atoms (lower case, in the order wanted for
    :attr:`ExplicitDFA.atoms`); MONA free variables not among them are appended.
    See the module docstring for the treatment of MONA's pre-initial state 0.
    """
    free_vars = [v.lower() for v in _one(_FREE_VARS_RE, text, "free variables").split()]
    all_atoms = tuple(dict.fromkeys([*atoms, *free_vars]))
    column = {a: free_vars.index(a) if a in free_vars else None for a in all_atoms}
    pre_initial = int(_one(_INITIAL_RE, text, "Initial state"))
    accepting = frozenset(
        int(s) for s in _one(_ACCEPTING_RE, text, "Accepting states").split()
    )
    mona_states = int(_one(_NUM_STATES_RE, text, "Automaton has N states"))

    decode = {"0": False, "1": True, "X": None}
    transitions: list[Transition] = []
    for src, pattern, dst in _iter_transitions(text):
        if len(pattern) != len(free_vars):
            raise MonaError(
                f"guard {pattern!r} does not match free variables {free_vars}"
            )
        guard = tuple(
            None if (c := column[a]) is None else decode[pattern[c]] for a in all_atoms
        )
        transitions.append(Transition(src, guard, dst))

    first = [t for t in transitions if t.src == pre_initial]
    targets = {t.dst for t in first}
    if len(targets) != 1 or any(g is not None for t in first for g in t.guard):
        raise MonaError(
            f"MONA pre-initial state {pre_initial} has no single mandatory transition:\n{text}"
        )
    (initial,) = targets
    if initial != pre_initial:
        # ltlf2dfa ignores all transitions leaving the pre-initial state.
        transitions = [t for t in transitions if t.src != pre_initial]

    by_state: dict[int, list[Transition]] = {}
    for t in transitions:
        by_state.setdefault(t.src, []).append(t)
    reachable = _reachable(initial, by_state)
    if pre_initial in reachable and initial != pre_initial:
        raise MonaError(
            f"MONA pre-initial state {pre_initial} is reachable again:\n{text}"
        )
    expected = mona_states if initial == pre_initial else mona_states - 1
    if len(reachable) != expected:
        raise MonaError(
            f"{len(reachable)} reachable states, MONA reports {mona_states}:\n{text}"
        )
    return ExplicitDFA(
        atoms=all_atoms,
        initial=initial,
        accepting=accepting & reachable,
        transitions=tuple(transitions),
        num_states=len(reachable),
        mona_output=text,
    )


def mona_dfa(
    ltlf2dfa_formula_text: str, timeout_s: float = _DEFAULT_TIMEOUT_S
) -> ExplicitDFA:
    """Compile an LTLf formula in ltlf2dfa syntax to an :class:`ExplicitDFA` with MONA.

    Raises ``lark`` / ltlf2dfa parse errors on bad syntax and :class:`MonaError`
    when MONA fails.  One call costs one MONA process (a few milliseconds for
    small formulas); nothing is cached except ltlf2dfa's parser object.
    """
    from ltlf2dfa.base import MonaProgram

    formula = _parse_formula(ltlf2dfa_formula_text)
    program = str(MonaProgram(formula).mona_program())
    return parse_mona_output(run_mona(program, timeout_s), _formula_atoms(formula))
