"""An FSPA in the Hanoi Omega-Automata format, version 1 (``tltlc compile --format hoa``).

HOA v1 describes automata over *infinite* words, so tltlc writes its DFA in Spot's encoding
of finite words (Spot's ``ltlfilt --from-ltlf``, ``autfilt --to-finite``; docs/formats.md,
"HOA"): a finite trace ``w = w0 … wn-1`` (``n >= 1``) stands for the infinite word in which
an extra atomic proposition ``alive`` holds at ``w0 … wn-1`` and then fails forever,
``w0+alive … wn-1+alive · (!alive)^ω``. The text is a Büchi automaton whose ω-language is
exactly the encoded language of the FSPA, so ``acc-name: Buchi`` means what it says:

- ``AP:`` the predicates of ``fspa.json`` in their order, quoted (AP ``j`` is predicate
  ``j``, the diagram's variable ``j``), then ``"alive"`` as the last AP ``n`` (``alive_``,
  ``alive__``, … if a predicate already has that name);
- ``State: q`` for each state id of ``fspa.json`` (the trap is named ``"trap"``), with one
  edge per ``(source, target)`` pair of ``fspa.json``, in its order, labelled with the
  edge's guard (its prime irredundant cover, the ``dnf`` of fspa.json) and ``alive``:
  ``0&!1&2 | 1&2``, or ``2`` for the always-true guard. The covers come from the diagram
  on demand (:class:`tltlc.automata.guards.GuardCache`), also past ``GUARDS_UP_TO_EDGES``;
- ``State: n "end" {0}``: the only accepting state, with the self-loop ``[!alive]``,
  entered by ``[!alive]`` from every final state (the trace ends after an accepted
  prefix);
- ``Start:`` the FSPA's initial state, unless it is final: then a state ``n+1 "start"``
  with the initial state's ``alive`` edges and no ``!alive`` edge (tltlc never accepts
  the empty trace, and neither does Spot's encoding, in which ``alive`` holds first);
- ``properties: trans-labels explicit-labels state-acc deterministic``: the labels of a
  state are disjoint (not ``complete``: a non-final state has no ``!alive`` edge).

``autfilt --to-finite`` turns this text back into the FSPA itself (``alive`` removed, the
states with a ``!alive`` edge made accepting, ``end`` dropped).
"""

from __future__ import annotations

from collections.abc import Sequence

from .. import __version__
from .fspa import Fspa
from .guards import Cube

ALIVE = "alive"


def _string(text: str) -> str:
    """A HOA string: C-like, double-quoted, ``\\`` and ``"`` escaped."""
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def alive_name(predicates: Sequence[str]) -> str:
    """The name of the ``alive`` AP: ``alive``, or with as many ``_`` appended as it takes
    to differ from every predicate."""
    name = ALIVE
    while name in predicates:
        name += "_"
    return name


def _label(cover: list[Cube], alive: int) -> str:
    """A cover of literal codes (``2*v`` for AP ``v``, ``2*v + 1`` for its negation), each
    cube conjoined with AP ``alive``, as a HOA label expression; ``f`` for no cube."""
    if not cover:
        return "f"
    return " | ".join("&".join([*(f"!{c >> 1}" if c & 1 else str(c >> 1) for c in cube),
                                str(alive)])
                      for cube in cover)


def fspa_to_hoa(fspa: Fspa) -> str:
    """The HOA v1 text of ``fspa`` in the ``alive`` encoding (deterministic: states and
    edges in ``fspa.json`` order, a final newline)."""
    guards = fspa.guards
    succ = fspa.diagram.successors
    n = fspa.num_states
    alive = len(fspa.predicates)          # the AP index of alive
    end = n                               # the accepting sink
    fresh_start = fspa.states[fspa.initial].final
    states = n + 1 + fresh_start
    aps = [*fspa.predicates, alive_name(fspa.predicates)]
    lines = [
        "HOA: v1",
        f"name: {_string(fspa.formula)}",
        f'tool: "tltlc" {_string(__version__)}',
        f"States: {states}",
        f"Start: {n + 1 if fresh_start else fspa.initial}",
        f"AP: {len(aps)}" + "".join(" " + _string(p) for p in aps),
        "acc-name: Buchi",
        "Acceptance: 1 Inf(0)",
        "properties: trans-labels explicit-labels state-acc deterministic",
        "--BODY--",
    ]

    def alive_edges(q: int) -> list[str]:
        covers = guards.state(q)
        return [f"[{_label(covers[t], alive)}] {t}" for t in succ(q)]

    for s in fspa.states:
        lines.append(f"State: {s.id}" + (' "trap"' if s.trap else ""))
        lines.extend(alive_edges(s.id))
        if s.final:
            lines.append(f"[!{alive}] {end}")
    lines.append(f'State: {end} "end" {{0}}')
    lines.append(f"[!{alive}] {end}")
    if fresh_start:
        lines.append(f'State: {n + 1} "start"')
        lines.extend(alive_edges(fspa.initial))
    lines.append("--END--")
    return "\n".join(lines) + "\n"
