"""An FSPA in the Hanoi Omega-Automata format, version 1 (``tltlc compile --format hoa``).

HOA has no header for automata over finite words. tltlc writes its DFA as the tools of the
LTLf world do (whose readers, e.g. hoa-utils, read it back): the final states carry
acceptance set 0, state-based (``State: q {0}``), under ``acc-name: Buchi`` and
``Acceptance: 1 Inf(0)``, and the automaton is read over finite words: a non-empty finite
trace is accepted when its run *ends* in a state of set 0. Nothing in the text says so (HOA
v1 has no such header, and a custom one trips hoa-utils' lexer): read as a Büchi automaton
over infinite words, the same text has another language.

The mapping (docs/formats.md, "HOA"):

- ``AP:`` the predicates of ``fspa.json`` in their order, quoted: AP ``j`` is predicate
  ``j`` (the diagram's variable ``j``);
- ``States:``, ``Start: 0``: the state ids of ``fspa.json``; the trap is named ``"trap"``;
- one edge per ``(source, target)`` pair of ``fspa.json``, in its order, labelled with the
  edge's guard over AP indices: its prime irredundant cover (the ``dnf`` of fspa.json),
  ``0&!1 | 2``, ``t`` for the always-true guard. The covers come from the diagram on demand
  (:class:`tltlc.automata.guards.GuardCache`), also past ``GUARDS_UP_TO_EDGES``, where
  ``fspa.json`` leaves them out;
- ``properties: trans-labels explicit-labels state-acc deterministic complete``: the
  guards of a state are disjoint and cover every letter.
"""

from __future__ import annotations

from .. import __version__
from .fspa import Fspa
from .guards import Cube


def _string(text: str) -> str:
    """A HOA string: C-like, double-quoted, ``\\`` and ``"`` escaped."""
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def _label(cover: list[Cube]) -> str:
    """A cover of literal codes (``2*v`` for AP ``v``, ``2*v + 1`` for its negation) as a
    HOA label expression; ``t`` for the empty cube, ``f`` for no cube."""
    if not cover:
        return "f"
    if cover == [()]:
        return "t"
    return " | ".join("&".join(f"!{c >> 1}" if c & 1 else str(c >> 1) for c in cube)
                      for cube in cover)


def fspa_to_hoa(fspa: Fspa) -> str:
    """The HOA v1 text of ``fspa`` (deterministic: states and edges in ``fspa.json`` order,
    a final newline)."""
    guards = fspa.guards
    succ = fspa.diagram.successors
    lines = [
        "HOA: v1",
        f"name: {_string(fspa.formula)}",
        f'tool: "tltlc" {_string(__version__)}',
        f"States: {fspa.num_states}",
        f"Start: {fspa.initial}",
        f"AP: {len(fspa.predicates)}" + "".join(" " + _string(p) for p in fspa.predicates),
        "acc-name: Buchi",
        "Acceptance: 1 Inf(0)",
        "properties: trans-labels explicit-labels state-acc deterministic complete",
        "--BODY--",
    ]
    for s in fspa.states:
        head = f"State: {s.id}"
        if s.trap:
            head += ' "trap"'
        if s.final:
            head += " {0}"
        lines.append(head)
        covers = guards.state(s.id)
        lines.extend(f"[{_label(covers[t])}] {t}" for t in succ(s.id))
    lines.append("--END--")
    return "\n".join(lines) + "\n"
