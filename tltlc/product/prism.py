"""The FSPA-augmented game as a PRISM MDP (docs/formats.md, "The PRISM export"): the team is
one decision maker, every agent a module, the automaton a module that reads the team's
state, and the question a bounded reachability property.

The model is written from the world file's own terms, not from the planner's tables, so that
a model checker that reads it (Storm, PRISM) is an independent check of
:mod:`tltlc.product.stochastic`:

- agent ``i`` is ``module agent<i>`` with its vertex ``x<i>`` and ``d<i>``, the request it
  served in the last step plus one (0: none). Its commands, all labelled ``[step]``, are its
  local choices at each vertex of its reach: stay; move to each neighbour in its reach
  (``1 - slip`` there, ``slip`` stays); serve each of its requests located at the vertex
  (``1 - fail`` served, ``fail`` nothing). PRISM's synchronous product of the agents'
  ``[step]`` commands is the joint action, their probabilities multiply: independent slips
  and failures;
- ``fin<k>``, request ``k`` finished in the last step: its owner served it (one owner); all
  its owners served it on one vertex (``serve: all``); one of them did (``serve: any``);
- ``p<j>``, the automaton's predicate ``j`` (its text in a comment), as a formula over the
  vertices of the agents and the finished flags it reads; its truth table over those is
  the bound predicate's (docs/predicates.md), enumerated here;
- ``module automaton``: ``q``, the FSPA state, and ``ph``, the phase. A team step is two
  transitions: ``[step]`` (the agents act, ``ph`` 0 -> 1), then ``[read]`` (``q`` follows
  the edge whose DNF guard holds on the new state, ``ph`` 1 -> 0). The model starts in the
  read phase at the automaton's initial state, so its first transition reads x_0. Final
  and trap states stop the agents (a self-loop).

The property ``Pmax=? [ F<=2H+1 "accept" ]`` (``.props``) is then the maximal probability
of reaching a final state within ``H`` team steps."""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from ..automata.fspa import Fspa
from ..errors import PlanError
from ..logic import syntax as S
from ..world.model import World
from ..world.predicates import ANY_AGENT, BoundPredicates, bind_atoms

MAX_CASES = 1 << 18   # rows of one predicate's truth table


def _prob(p: float) -> str:
    """A probability as PRISM reads it back to the same double."""
    return repr(float(p))


def _branch(p_bad: float, ok: str, bad: str) -> str:
    """``ok`` with probability ``1 - p_bad``, else ``bad``."""
    if p_bad <= 0.0:
        return ok
    return f"{_prob(1.0 - p_bad)}:{ok} + {_prob(p_bad)}:{bad}"


def _reads(node: object, world: World) -> tuple[set[int], set[int]]:
    """The agents whose vertices and the requests whose finished flags a predicate reads."""
    agents: set[int] = set()
    requests: set[int] = set()

    def walk(t: object) -> None:
        if isinstance(t, S.Compare):
            walk(t.left)
            walk(t.right)
        elif isinstance(t, S.Atom):
            walk(t.term)
        elif isinstance(t, S.Arith):
            walk(t.left)
            walk(t.right)
        elif isinstance(t, S.Neg):
            walk(t.operand)
        elif isinstance(t, S.Call):
            first = t.args[0] if t.args else None
            name = first.id if isinstance(first, S.Name) else None
            if t.name in ("go", "do"):
                r = world.request_index(name) if name is not None else None
                if r is None:
                    raise PlanError(f"the PRISM export cannot read {t.name}({name})")
                if t.name == "go":
                    agents.update(world.requests[r].owners)
                else:
                    requests.add(r)
            elif t.name == "in" and name == ANY_AGENT:
                agents.update(range(len(world.agents)))
            else:
                i = world.agent_index(name) if name is not None else None
                if i is None:
                    raise PlanError(f"the PRISM export cannot read {t.name}({name})")
                agents.add(i)
        elif isinstance(t, S.Name):   # a bare name: read everything
            agents.update(range(len(world.agents)))
            requests.update(range(len(world.requests)))

    walk(node)
    return agents, requests


def _truth_formula(j: int, node: object, world: World, bound: BoundPredicates) -> str:
    """Predicate ``j`` as a PRISM Boolean expression over ``x<i>`` and ``fin<k>``."""
    agents, requests = (sorted(s) for s in _reads(node, world))
    spots = [sorted(set(world.agents[i].reach) | {world.agents[i].start}) for i in agents]
    cases = 1
    for s in spots:
        cases *= len(s)
    cases <<= len(requests)
    if cases > MAX_CASES:
        raise PlanError(f"the PRISM export of predicate {bound.names[j]!r} needs a truth table "
                        f"of {cases} rows, more than {MAX_CASES}",
                        hint="a predicate that reads fewer agents at once exports")
    combos = list(itertools.product(*spots, *([False, True] for _ in requests)))
    B = len(combos)
    starts = np.array([a.start for a in world.agents], dtype=np.int64)
    pos = np.tile(starts, (B, 1))
    fin = np.zeros((B, len(world.requests)), dtype=bool)
    arr = np.array(combos, dtype=np.int64).reshape(B, len(agents) + len(requests))
    for c, i in enumerate(agents):
        pos[:, i] = arr[:, c]
    for c, k in enumerate(requests):
        fin[:, k] = arr[:, len(agents) + c].astype(bool)
    truth = np.asarray(bound.truth(pos, fin))[:, j]
    if truth.all():
        return "true"
    if not truth.any():
        return "false"

    def conj(row: Sequence[int]) -> str:
        lits = [f"x{i}={int(row[c])}" for c, i in enumerate(agents)]
        lits += [f"fin{k}" if row[len(agents) + c] else f"!fin{k}"
                 for c, k in enumerate(requests)]
        return "(" + " & ".join(lits) + ")"

    if len(agents) == 1 and not requests:
        vs = [f"x{agents[0]}={int(r[0])}" for r, ok in zip(combos, truth, strict=True) if ok]
        return "(" + " | ".join(vs) + ")"
    true_rows = [r for r, ok in zip(combos, truth, strict=True) if ok]
    false_rows = [r for r, ok in zip(combos, truth, strict=True) if not ok]
    if len(true_rows) <= len(false_rows):
        return "(" + " | ".join(conj(r) for r in true_rows) + ")"
    return "!(" + " | ".join(conj(r) for r in false_rows) + ")"


def export_prism(world: World, fspa: Fspa, *, predicates: BoundPredicates | None = None,
                 horizon: int | None = None) -> tuple[str, str]:
    """``(model, props)``: the PRISM MDP of the game and its property file (module
    docstring)."""
    if not isinstance(fspa, Fspa):
        raise PlanError("the PRISM export writes one automaton; this spec's automaton is "
                        f"decomposed into {len(fspa.components)} components",
                        hint="compile with --decompose never")
    H = world.horizon if horizon is None else int(horizon)
    bound = predicates if predicates is not None else bind_atoms(
        fspa.predicate_nodes, world, fspa.predicates)
    g = world.graph
    V, R = g.num_vertices, len(world.requests)
    out = ["// tltlc: the FSPA-augmented game as a PRISM MDP (docs/formats.md)",
           f"// world: {_comment(world.name)}; horizon {H}; one team step = [step] then [read]",
           f"// formula: {_comment(fspa.formula)}",
           "mdp", ""]
    stop = [str(q) for q in range(fspa.num_states)
            if fspa.states[q].final or fspa.states[q].trap]
    out.append("formula stop = " + (" | ".join(f"q={q}" for q in stop) if stop else "false")
               + ";")
    for k, req in enumerate(world.requests):
        owners = req.owners
        if len(owners) == 1:
            f = f"d{owners[0]}={k + 1}"
        elif req.serve == "any":
            f = " | ".join(f"d{i}={k + 1}" for i in owners)
        else:
            f = " & ".join([f"d{i}={k + 1}" for i in owners]
                           + [f"x{owners[0]}=x{i}" for i in owners[1:]])
        out.append(f"formula fin{k} = ({f});   // {_comment(req.name)}")
    for j, node in enumerate(fspa.predicate_nodes):
        out.append(f"// p{j}: {_comment(fspa.predicates[j])}")
        out.append(f"formula p{j} = {_truth_formula(j, node, world, bound)};")
    out.append("")
    for i, ag in enumerate(world.agents):
        reach = set(ag.reach) | {ag.start}
        out.append(f"module agent{i}   // {_comment(ag.name)}")
        out.append(f"  x{i} : [0..{V - 1}] init {ag.start};")
        out.append(f"  d{i} : [0..{R}] init 0;")
        for v in sorted(reach):
            guard = f"[step] ph=0 & !stop & x{i}={v} ->"
            out.append(f"  {guard} (d{i}'=0);")
            targets = sorted({w for w in g.neighbors[v]
                              if w is not None and w in reach and g.present[w]})
            for w in targets:
                out.append(f"  {guard} " + _branch(ag.slip, f"(x{i}'={w})&(d{i}'=0)",
                                                   f"(d{i}'=0)") + ";")
            for k in ag.services:
                if v in world.requests[k].at:
                    out.append(f"  {guard} " + _branch(ag.fail, f"(d{i}'={k + 1})",
                                                       f"(d{i}'=0)") + ";")
        out.append("endmodule")
        out.append("")
    out.append("module automaton")
    out.append(f"  q : [0..{fspa.num_states - 1}] init {fspa.initial};")
    out.append("  ph : [0..1] init 1;")
    out.append("  [step] ph=0 & !stop -> (ph'=1);")
    out.append("  [] ph=0 & stop -> true;")
    index = {p: j for j, p in enumerate(fspa.predicates)}
    for e in fspa.edges:
        cubes = []
        for cube in e.dnf:
            lits = [f"p{index[a]}" if pol else f"!p{index[a]}" for a, pol in cube]
            cubes.append("(" + " & ".join(lits) + ")" if lits else "true")
        guard = " | ".join(cubes) if cubes else "false"
        out.append(f"  [read] ph=1 & q={e.source} & ({guard}) -> (q'={e.target})&(ph'=0);")
    out.append("endmodule")
    out.append("")
    finals = [f"q={q}" for q in fspa.finals]
    out.append('label "accept" = ' + (" | ".join(finals) if finals else "false") + ";")
    model = "\n".join(out) + "\n"
    props = (f"// the maximal probability of a final automaton state within the horizon: "
             f"{H} team steps = {2 * H} transitions after the read of x_0\n"
             f'Pmax=? [ F<={2 * H + 1} "accept" ]\n')
    return model, props


def _comment(text: str) -> str:
    """Text safe inside a one-line PRISM comment."""
    return " ".join(str(text).split())
