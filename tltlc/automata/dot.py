"""The one DOT emitter: an FSPA as Graphviz source (``fspa.dot``, ``tltlc render fspa``).

The drawing: an arrow into the initial state, final states double-circled (green), the trap
red and labelled ``trap`` (and the edges into it red), each state's energy ``J`` and ``Jw``,
when given, in small type under its id -- inside the circle, where Graphviz's external labels
would overlap the edges --, guards in Unicode (:func:`tltlc.automata.guards.guard_lines`:
``go(s1) ∧ ¬do(s1)``, each cube on its own line, ``∨`` in front of all but the first, at most
three literals a line), the edges leaving one state in one colour (so that a guard can be
matched with its edge), self-loops light grey and dashed. Deterministic: states and edges in
file order.

A *large* automaton (more than :data:`LARGE_PAST_EDGES` edges) is laid out in ranks that
follow a breadth-first tree from the initial state: only the tree's edges constrain the
ranks (``constraint=false`` on the others). Graphviz's own ranking of a dense automaton
with many edges back towards the initial state is slow (for the literal paper spec, 90
states and 1292 edges, `dot` ran for minutes: its ranking put the states on 50 ranks, and
each edge crossing k ranks is k nodes of the layout); along the tree it takes under a
second. The *summary* drawing (``summary=True``, what ``tltlc render fspa`` draws of a
large automaton by default) has the same states, no guards and no self-loops, and one
thin arrow per pair of states, with two heads where the edges go both ways.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .fspa import Fspa
from .guards import GUARDS_UP_TO_EDGES, GUARDS_UP_TO_PATHS, guard_lines, guards_fit

if TYPE_CHECKING:
    from .product import ProductFspa

#: past this many edges an automaton is drawn along a breadth-first tree (above), and
#: ``tltlc render fspa`` draws its summary unless asked for every guard (``--style full``);
#: the suite's largest task (warehouse, 316 edges) stays below it
LARGE_PAST_EDGES = 400
NODESEP = "  nodesep=0.3; ranksep=1.1; newrank=true;"
# the edges of a large summary pass between the states as hundreds of layout nodes per
# rank: packed tightly, the literal paper spec's summary is about 14 x 32 in, not 14 x 95
NODESEP_SUMMARY = "  nodesep=0.02; ranksep=1.1; newrank=true;"

FONT = "DejaVu Sans"
LITERALS_PER_LINE = 3
TRAP_COLOR = "red"
TRAP_FILL = "#fde4e4"
TRAP_EDGE_COLOR = "#d62728"
FINAL_COLOR = "#2e7d32"
FINAL_FILL = "#e3f4e3"
LOOP_COLOR = "gray65"
LOOP_FONT_COLOR = "gray45"
# dark, mutually distinct colours; no red and no light grey (they mean trap and self-loop)
EDGE_COLORS = ("#1f5fa8", "#2e8b2e", "#7b3fa0", "#8c564b", "#00838f", "#d9730d",
               "#455a64", "#7a7a00", "#000000", "#3949ab")


def _esc(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')


def _left_lines(lines: list[str]) -> str:
    """A DOT string of left-justified lines (each ends with ``\\l``)."""
    return '"' + "".join(_esc(line) + "\\l" for line in lines) + '"'


def _num(v: float | None) -> str:
    return "∞" if v is None else f"{v:g}"


def _state_label(sid: int, trap: bool, J: dict[int, float | None] | None,
                 Jw: dict[int, float | None] | None) -> str:
    """An HTML-like label: the id, and under it (smaller) ``J`` and ``Jw``."""
    small = []
    if J is not None:
        small.append(f"J={_num(J.get(sid))}")
    if Jw is not None:
        small.append(f"Jw={_num(Jw.get(sid))}")
    color = TRAP_COLOR if trap else "gray25"
    text = f'<font point-size="15"><b>{sid}</b></font>'
    if small:
        text += f'<br/><font point-size="8" color="{color}">' + "<br/>".join(small) + "</font>"
    return "<" + text + ">"


def tree_parents(fspa: Fspa) -> dict[int, int]:
    """The breadth-first tree from the initial state over the edges in file order: each
    reachable state but the initial one -> the state that first reaches it."""
    succ: dict[int, list[int]] = {}
    for q, t in fspa.edge_pairs():
        succ.setdefault(q, []).append(t)
    parent: dict[int, int] = {}
    seen = {fspa.initial}
    queue = [fspa.initial]
    for q in queue:
        for t in succ.get(q, ()):
            if t not in seen:
                seen.add(t)
                parent[t] = q
                queue.append(t)
    return parent


def fspa_to_dot(fspa: Fspa, J: dict[int, float | None] | None = None,
                Jw: dict[int, float | None] | None = None, *, summary: bool = False) -> str:
    """The Graphviz source of the drawing (deterministic: states and edges in file order).

    Edges leaving one state share a colour (their guards too), so that a guard can be told
    to belong to its edge; edges into the trap are red, self-loops light grey and dashed.
    ``summary``: no guards, no self-loops, one arrow per pair of states (module doc)."""
    size = _size(J, Jw)
    lines = [
        "digraph fspa {",
        "  rankdir=LR;",
        NODESEP,
        *_defaults(size),
        '  __init [shape=point, label="", width=0.08, style=filled, fillcolor=black];',
        f"  __init -> q{fspa.initial} [penwidth=1.4];",
    ]
    body, large = _body(fspa, J, Jw, summary, "q", "  ", size)
    if summary:
        lines[1:1] = _summary_title(fspa.num_states, len(fspa.edge_pairs()))
        if large:
            lines[lines.index(NODESEP)] = NODESEP_SUMMARY
    lines.extend(body)
    lines.append("}")
    return "\n".join(lines) + "\n"


def _size(J: dict[int, float | None] | None, Jw: dict[int, float | None] | None) -> float:
    return 0.5 if J is None and Jw is None else (0.62 if J is None or Jw is None else 0.72)


def _defaults(size: float) -> list[str]:
    return [
        f'  graph [fontname="{FONT}", fontsize=11];',
        f'  node [shape=circle, fontname="{FONT}", width={size}, fixedsize=true,'
        ' style=filled, fillcolor=white, penwidth=1.4];',
        f'  edge [fontname="{FONT}", fontsize=9, arrowsize=0.7, penwidth=1.1];',
    ]


def _body(fspa: Fspa, J: dict[int, float | None] | None, Jw: dict[int, float | None] | None,
          summary: bool, prefix: str, indent: str, size: float) -> tuple[list[str], bool]:
    """The states' and edges' lines of one automaton (its nodes named ``prefix`` + id), and
    whether it is large (:data:`LARGE_PAST_EDGES`)."""
    lines = []
    for s in fspa.states:
        attrs = [f"label={_state_label(s.id, s.trap, J, Jw)}"]
        if s.final:
            attrs.append(f'shape=doublecircle, width={size + 0.08}, color="{FINAL_COLOR}", '
                         f'fillcolor="{FINAL_FILL}"')
        if s.trap:
            attrs.append(f'color={TRAP_COLOR}, fontcolor={TRAP_COLOR}, fillcolor="{TRAP_FILL}",'
                         ' penwidth=2.2, xlabel=<<font color="red">trap</font>>')
        lines.append(f"{indent}{prefix}{s.id} [{', '.join(attrs)}];")
    trap = {s.id for s in fspa.states if s.trap}
    pairs = fspa.edge_pairs()
    sources = sorted({q for q, t in pairs if q != t})
    colour = {q: EDGE_COLORS[k % len(EDGE_COLORS)] for k, q in enumerate(sources)}
    large = len(pairs) > LARGE_PAST_EDGES
    parent = tree_parents(fspa) if large else None
    if summary:
        lines.extend(_summary_edges(pairs, trap, colour, parent, prefix, indent))
        return lines, large
    labelled = guards_fit(len(pairs), fspa.diagram)
    if not labelled:
        lines.append(f"{indent}// {len(pairs)} edges: guards left out past "
                     f"{GUARDS_UP_TO_EDGES} edges or {GUARDS_UP_TO_PATHS} diagram paths "
                     "(fspa.json's diagram holds them)")
    edges = fspa.edges if labelled else [None] * len(pairs)
    for (source, target), e in zip(pairs, edges, strict=True):
        attrs = []
        if e is not None:
            attrs.append(
                f"label={_left_lines(guard_lines(e.dnf, fspa.predicates, LITERALS_PER_LINE))}")
        if source == target:
            attrs.append(f"style=dashed, color={LOOP_COLOR}, fontcolor={LOOP_FONT_COLOR}, "
                         "fontsize=8, arrowsize=0.5")
        elif target in trap:
            attrs.append(f'color="{TRAP_EDGE_COLOR}", fontcolor="{TRAP_EDGE_COLOR}"')
        else:
            attrs.append(f'color="{colour[source]}", fontcolor="{colour[source]}"')
        if parent is not None and source != target and parent.get(target) != source:
            attrs.append("constraint=false")
        lines.append(f"{indent}{prefix}{source} -> {prefix}{target} [{', '.join(attrs)}];")
    return lines, large


def product_to_dot(prod: ProductFspa, J: list[dict[int, float | None]] | None = None, *,
                   summary: bool = False) -> str:
    """A decomposed automaton: one cluster per component (labelled with its conjuncts),
    each drawn as :func:`fspa_to_dot` draws one automaton (its own initial arrow, final
    states, trap, J from ``J[c]``); nodes ``c<k>q<id>``. The product's states are tuples of
    one state per component; it is never drawn multiplied out."""
    size = _size(None if J is None else J[0], None)
    sizes = ", ".join(str(c.num_states) for c in prod.components)
    note = (f"{len(prod.components)} components of {sizes} states (product "
            f"{prod.num_codes} codes): a state is one state of each, final where every "
            "component is, trapped where one is")
    lines = [
        "digraph fspa {",
        f'  label="{_esc(note)}\\l"; labelloc=t; labeljust=l;',
        "  rankdir=LR;",
        NODESEP,
        *_defaults(size),
    ]
    for k, comp in enumerate(prod.components):
        prefix = f"c{k}q"
        title = f"component {k}: " + " & ".join(prod.parts[k])
        lines.append(f"  subgraph cluster_c{k} {{")
        lines.append(f'    label="{_esc(title)}"; labeljust=l; style=rounded; '
                     'color=gray60;')
        lines.append(f'    __init{k} [shape=point, label="", width=0.08, style=filled, '
                     'fillcolor=black];')
        lines.append(f"    __init{k} -> {prefix}{comp.initial} [penwidth=1.4];")
        body, _ = _body(comp, None if J is None else J[k], None, summary, prefix, "    ",
                        size)
        lines.extend(body)
        lines.append("  }")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _summary_title(states: int, edges: int) -> list[str]:
    note = (f"{states} states, {edges} edges: a summary without guards and self-loops, "
            "one arrow per pair of states (two heads: both ways)\\l"
            "tltlc render fspa --style full draws every guard\\l")
    return [f'  label="{note}"; labelloc=t; labeljust=l;']


def _summary_edges(pairs: tuple[tuple[int, int], ...], trap: set[int],
                   colour: dict[int, str], parent: dict[int, int] | None,
                   prefix: str = "q", indent: str = "  ") -> list[str]:
    """One thin arrow per unordered pair of states, with two heads when both directions are
    edges, in the direction of the pair's first edge (of its tree edge, in a large drawing,
    where only the breadth-first tree's edges constrain the ranks); self-loops left out."""
    edges = set(pairs)
    seen: set[tuple[int, int]] = set()
    out = []
    for q, t in pairs:
        key = (min(q, t), max(q, t))
        if q == t or key in seen:
            continue
        seen.add(key)
        both = (t, q) in edges
        if both and parent is not None and parent.get(q) == t:
            q, t = t, q
        attrs = ["arrowsize=0.5", "penwidth=0.6"]
        if both:
            attrs.append("dir=both")
        attrs.append(f'color="{TRAP_EDGE_COLOR if t in trap else colour[q]}"')
        if parent is not None and parent.get(t) != q:
            attrs.append("constraint=false")
        out.append(f"{indent}{prefix}{q} -> {prefix}{t} [{', '.join(attrs)}];")
    return out
