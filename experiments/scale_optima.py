"""The optima of the scale suite (specs/scale/, listed in specs/scale/scale.json), computed
sub-team by sub-team: no search over the whole team's product, which no planner can hold.

For each task the spec's top-level conjunction (definitions expanded) is split into
sub-teams, from the files alone:

- two agents are in one sub-team when they own a request together, or when a conjunct
  names both (through ``go``/``do`` of a request they own, or ``at``/``dist``/``in`` of the
  agent), except for the two kinds of conjunct below;
- a conjunct ``!do(x) U do(y)`` ("x not before y") links nobody: it belongs to the
  sub-team of ``x`` and ``y`` when that is one sub-team, and is a *cross* conjunct between
  two sub-teams otherwise;
- a conjunct ``G !in(any, z)`` links nobody either: every sub-team gets it, read over its
  own agents (the whole conjunct is the conjunction of those).

Each sub-team is planned exactly (``tltlc.product.plan.plan``) in a *sub-world*: the
task's world with only the sub-team's agents, the requests they own and the zones their
conjuncts name, and a spec of only its conjuncts. Agents never block each other
(``tltlc/product/dynamics.py``: each agent's move depends on its own position only), a
request is finished only by its owners, and every sub-spec is implied by the whole spec,
so the team's makespan is at least every sub-team's: **max of the sub-team optima is a
lower bound**. It is the optimum when a team plan of that makespan exists; the script
looks for one: it joins the sub-team plans, each either idling after its last step or
waiting in place before it (so that its last service comes at the team's makespan, the
latest any "not before" can ask for), and evaluates the *whole* spec on each joined
trajectory (robustness > 0 means satisfied; docs/semantics.md, the sign property). A
satisfying one makes the bound the optimum (``kind: optimum``); else it stays
``kind: lower_bound``.

Usage (from the repository root)::

    python experiments/scale_optima.py                 # print every task's figures
    python experiments/scale_optima.py --check         # compare with scale.json (1: a mismatch)
    python experiments/scale_optima.py --write         # rewrite scale.json's computed fields
    python experiments/scale_optima.py --subworlds DIR # also write each sub-team's spec and world
    python experiments/scale_optima.py NAME ...        # only these tasks
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from tltlc.automata.fspa import compile_formula
from tltlc.errors import TltlcError
from tltlc.logic import syntax as S
from tltlc.logic.parse import parse_spec
from tltlc.logic.printer import to_text
from tltlc.logic.robustness import robustness_batch
from tltlc.product.plan import Plan, plan
from tltlc.world.load import load_world, load_world_text
from tltlc.world.model import World
from tltlc.world.predicates import check_spec_against_world

ROOT = Path(__file__).resolve().parent.parent
SCALE = ROOT / "specs" / "scale"
LIST = SCALE / "scale.json"

# the fields of a scale.json entry this script computes (the others are written by hand)
COMPUTED = ("agents", "horizon", "grid", "blocked", "joint_tuples", "conjuncts", "subteams",
            "kind", "optimum", "lower_bound", "how")


class SplitError(TltlcError):
    """A spec this script cannot split into sub-teams."""


# ------------------------------------------------------------------- the split


@dataclass(frozen=True)
class SubTeam:
    agents: tuple[str, ...]        # world order
    requests: tuple[str, ...]      # the requests they own, world order
    conjuncts: tuple[S.Formula, ...]
    spec_text: str
    world_text: str

    @property
    def name(self) -> str:
        return "+".join(self.agents)


@dataclass(frozen=True)
class Split:
    world: World
    spec: S.Spec
    conjuncts: tuple[S.Formula, ...]   # the top-level conjuncts of the whole spec
    subteams: tuple[SubTeam, ...]
    cross: tuple[S.Formula, ...]       # "not before" conjuncts between sub-teams


def conjuncts(f: S.Formula) -> list[S.Formula]:
    """The top-level conjuncts of ``f``, left to right."""
    if isinstance(f, S.And):
        return conjuncts(f.left) + conjuncts(f.right)
    return [f]


def _calls(t: object) -> list[S.Call]:
    if isinstance(t, S.Call):
        return [t] + [c for a in t.args for c in _calls(a)]
    if isinstance(t, S.Arith):
        return _calls(t.left) + _calls(t.right)
    if isinstance(t, S.Neg):
        return _calls(t.operand)
    return []


def _arg(c: S.Call, i: int, spec: S.Spec) -> str:
    if len(c.args) <= i or not isinstance(c.args[i], S.Name):
        raise SplitError(f"{spec.path}: cannot read the arguments of {c.name}(...)")
    arg = c.args[i]
    assert isinstance(arg, S.Name)
    return arg.id


def _agents_of(f: S.Formula, world: World, spec: S.Spec) -> set[str]:
    """The agents a formula's atoms depend on; ``any`` for ``in(any, z)``."""
    owners = {r.name: {world.agents[i].name for i in r.owners} for r in world.requests}
    out: set[str] = set()
    for p in S.predicates(f):
        terms = [p.term] if isinstance(p, S.Atom) else [p.left, p.right]
        for c in (c for t in terms for c in _calls(t)):
            if c.name in ("go", "do"):
                out |= owners.get(_arg(c, 0, spec), set())
            elif c.name in ("at", "dist", "in"):
                out.add(_arg(c, 0, spec))
    return out


def _not_before(f: S.Formula) -> tuple[str, str] | None:
    """``(x, y)`` for a conjunct ``!do(x) U do(y)``, else None."""
    def done(g: S.Formula) -> str | None:
        if (isinstance(g, S.Atom) and isinstance(g.term, S.Call) and g.term.name == "do"
                and len(g.term.args) == 1 and isinstance(g.term.args[0], S.Name)):
            return g.term.args[0].id
        return None
    if isinstance(f, S.Until) and isinstance(f.left, S.Not):
        x, y = done(f.left.operand), done(f.right)
        if x is not None and y is not None:
            return x, y
    return None


def _any_safety(f: S.Formula) -> str | None:
    """The zone of a conjunct ``G !in(any, z)``, else None."""
    if (isinstance(f, S.Always) and isinstance(f.operand, S.Not)
            and isinstance(f.operand.operand, S.Atom)):
        t = f.operand.operand.term
        if (isinstance(t, S.Call) and t.name == "in" and len(t.args) == 2
                and all(isinstance(a, S.Name) for a in t.args)):
            a0, a1 = t.args
            assert isinstance(a0, S.Name) and isinstance(a1, S.Name)
            if a0.id == "any":
                return a1.id
    return None


def _zones_of(fs: list[S.Formula]) -> set[str]:
    out = set()
    for f in fs:
        for p in S.predicates(f):
            terms = [p.term] if isinstance(p, S.Atom) else [p.left, p.right]
            for c in (c for t in terms for c in _calls(t)):
                if c.name == "in" and len(c.args) == 2 and isinstance(c.args[1], S.Name):
                    out.add(c.args[1].id)
    return out


def _shown(path: str | Path) -> str:
    """``path`` relative to the repository root where it lies inside it."""
    p = Path(path).resolve()
    return str(p.relative_to(ROOT)) if p.is_relative_to(ROOT) else str(path)


def split(spec_path: str | Path, world_path: str | Path) -> Split:
    """The sub-teams of a task (module docstring); every sub-team's spec and world text."""
    world = load_world(world_path)
    text = Path(spec_path).read_text(encoding="utf-8")
    spec = parse_spec(text, str(spec_path))
    check_spec_against_world(spec, world, spec_path=str(spec_path))
    raw = yaml.safe_load(Path(world_path).read_text(encoding="utf-8"))
    names = [a.name for a in world.agents]
    parent = {a: a for a in names}

    def find(a: str) -> str:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    def link(group: set[str]) -> None:
        first, *rest = sorted(group, key=names.index)
        for b in rest:
            parent[find(b)] = find(first)

    for r in world.requests:
        link({world.agents[i].name for i in r.owners})
    parts = conjuncts(spec.formula)
    kinds: list[tuple[str, set[str]]] = []
    for c in parts:
        agents = _agents_of(c, world, spec)
        if _any_safety(c) is not None:
            kinds.append(("safety", set()))
        elif _not_before(c) is not None:
            kinds.append(("order", agents))
        elif "any" in agents:
            raise SplitError(f"{spec_path}: the conjunct {to_text(c)} reads in(any, ...) and "
                             "is not of the form G !in(any, z)",
                             hint="only G !in(any, z) can be split over sub-teams")
        elif not agents:
            raise SplitError(f"{spec_path}: the conjunct {to_text(c)} names no agent")
        else:
            kinds.append(("link", agents))
            link(agents)
    teams: dict[str, list[str]] = {}
    for a in names:
        teams.setdefault(find(a), []).append(a)
    cross: list[S.Formula] = []
    own: dict[str, list[S.Formula]] = {root: [] for root in teams}
    for c, (kind, agents) in zip(parts, kinds, strict=True):
        if kind == "safety":
            for root in own:
                own[root].append(c)
            continue
        roots = {find(a) for a in agents}
        if len(roots) == 1:
            own[roots.pop()].append(c)
        else:
            cross.append(c)
    subteams = []
    for root, members in teams.items():
        mine = set(members)
        reqs = [r.name for r in world.requests
                if {world.agents[i].name for i in r.owners} <= mine]
        fs = own[root]
        if not any(k != "safety" for k, _ in
                   (kinds[parts.index(c)] for c in fs)):
            raise SplitError(f"{spec_path}: no conjunct of the spec is about the agents "
                             f"{', '.join(members)}",
                             hint="every sub-team needs a task of its own")
        zones = _zones_of(fs)
        keep = {"requests": set(reqs), "agents": mine, "zones": zones}
        sub = {"format": raw["format"], "version": raw["version"],
               "name": f"{world.name}-{'+'.join(members)}"}
        for k, v in raw.items():
            if k in keep:
                if keep[k]:
                    sub[k] = {n: x for n, x in v.items() if n in keep[k]}
            elif k not in sub:
                sub[k] = v
        world_text = yaml.safe_dump(sub, sort_keys=False, default_flow_style=None, width=100)
        spec_text = (f"# the conjuncts of {_shown(spec_path)} about {', '.join(members)} "
                     "(experiments/scale_optima.py)\n"
                     "spec " + "\n   & ".join(f"({to_text(c)})" for c in fs) + "\n")
        subteams.append(SubTeam(tuple(members), tuple(reqs), tuple(fs), spec_text, world_text))
    return Split(world, spec, tuple(parts), tuple(subteams), tuple(cross))


# ------------------------------------------------------------------ the figures


def joint_tuples(world: World) -> int:
    """The joint product of position tuples: the product of the agents' reach sizes."""
    return math.prod(len(a.reach) for a in world.agents)


def plan_subteam(st: SubTeam) -> tuple[Plan, World]:
    """The sub-team's exact plan in its sub-world (raises when it is not realizable)."""
    world = load_world_text(st.world_text, f"<{st.name}>.yaml")
    fspa = compile_formula(parse_spec(st.spec_text, f"<{st.name}>.tltl").formula)
    result = plan(world, fspa)
    if not result.realizable:
        raise SplitError(f"sub-team {st.name}: not realizable: {result.reason}")
    return result, world


def _trajectory(sp: Split, plans: list[Plan], variant: tuple[str, ...], T: int
                ) -> tuple[np.ndarray, np.ndarray]:
    """The team's positions ``[T+1, n]`` and finished sets ``[T+1, R]`` when every sub-team
    plays its plan, idling after its end (``end``) or waiting before its last step (``last``)."""
    w = sp.world
    agent = {a.name: i for i, a in enumerate(w.agents)}
    req = {r.name: i for i, r in enumerate(w.requests)}
    pos = np.array([[a.start for a in w.agents]] * (T + 1), dtype=np.int64)
    fin = np.zeros((T + 1, len(w.requests)), dtype=bool)
    for p, how in zip(plans, variant, strict=True):
        n = len(p.fspa_states) - 1
        steps = list(range(n + 1))
        if how == "end":
            order = steps + [n] * (T - n)
        else:
            order = steps[:-1] + [n - 1] * (T - n) + [n]
        for t, s in enumerate(order):
            repeat = t > 0 and how == "last" and s == n - 1 and order[t - 1] == n - 1
            repeat = repeat or (how == "end" and t > n)
            for ap in p.agents:
                pos[t, agent[ap.agent]] = ap.steps[s].vertex
            if not repeat:
                for r in p.finished[s]:
                    fin[t, req[r]] = True
    return pos, fin


def witness(sp: Split, plans: list[Plan]) -> tuple[str, ...] | None:
    """The first joining of the sub-team plans (``end``/``last`` per sub-team, in
    sub-team order, ``end`` first) whose trajectory satisfies the whole spec, or None."""
    T = max(len(p.fspa_states) - 1 for p in plans)
    options = [("end",) if len(p.fspa_states) - 1 in (0, T) else ("end", "last")
               for p in plans]
    variants = list(itertools.product(*options))
    bound = check_spec_against_world(sp.spec, sp.world)
    values = np.stack([bound.values(*_trajectory(sp, plans, v, T)) for v in variants])
    rho = robustness_batch(sp.spec.formula, values, list(bound.names))
    good = np.flatnonzero(rho > 0)
    return variants[int(good[0])] if len(good) else None


def compute(entry: dict, *, subworlds: Path | None = None, verbose: bool = True) -> dict:
    """The computed fields of a scale.json entry (``name``, ``spec``, ``world`` given)."""
    sp = split(ROOT / entry["spec"], ROOT / entry["world"])
    w = sp.world
    assert w.graph.grid is not None
    rows, cols = w.graph.grid
    plans, subs = [], []
    for st in sp.subteams:
        t0 = time.perf_counter()
        p, _ = plan_subteam(st)
        seconds = time.perf_counter() - t0
        plans.append(p)
        subs.append({"agents": list(st.agents), "requests": list(st.requests),
                     "conjuncts": len(st.conjuncts), "optimum": p.makespan})
        if verbose:
            print(f"  {entry['name']}: sub-team {st.name}: optimum {p.makespan}, "
                  f"{p.explored} product states, {seconds:.2f} s", flush=True)
        if subworlds is not None:
            d = subworlds / entry["name"]
            d.mkdir(parents=True, exist_ok=True)
            (d / f"{st.name}.tltl").write_text(st.spec_text, encoding="utf-8")
            (d / f"{st.name}.yaml").write_text(st.world_text, encoding="utf-8")
    value = max(int(p.makespan or 0) for p in plans)
    found = witness(sp, plans)
    waits = [st.name for st, v in zip(sp.subteams, found or (), strict=False) if v == "last"]
    n = len(sp.cross)
    how = (f"max of the {len(sp.subteams)} sub-team optima"
           + (f", {n} \"not before\" conjunct{'s' if n > 1 else ''} between sub-teams left out"
              if n else ""))
    if found is not None:
        how += ("; a joined team plan of that makespan satisfies the whole spec"
                + (f" ({', '.join(waits)} wait before their last step)" if waits else
                   " (every sub-team idles after its end)"))
    else:
        how += "; no joined team plan of that makespan satisfies the whole spec"
    kind = "optimum" if found is not None else "lower_bound"
    return {
        "agents": len(w.agents), "horizon": w.horizon, "grid": f"{rows}x{cols}",
        "blocked": sum(1 for p in w.graph.present if not p),
        "joint_tuples": joint_tuples(w), "conjuncts": len(sp.conjuncts),
        "subteams": subs, "kind": kind, kind: value, "how": how,
    }


def entry_of(old: dict, computed: dict) -> dict:
    """``old`` with its computed fields replaced (key order: name, spec, world, computed)."""
    keep = {k: v for k, v in old.items() if k not in COMPUTED}
    return {**{k: keep.pop(k) for k in ("name", "spec", "world")}, **computed, **keep}


def mismatches(old: dict, computed: dict) -> list[str]:
    """What differs between a scale.json entry and the computed figures."""
    new = entry_of(old, computed)
    return [f"{old['name']}: {k}: scale.json has {old.get(k)!r}, computed {new.get(k)!r}"
            for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]


def dumps(entries: list[dict]) -> str:
    """scale.json's text: one key a line, one sub-team a line."""
    out = []
    for e in entries:
        lines = []
        for k, v in e.items():
            if k == "subteams":
                subs = ",\n".join(f"      {json.dumps(s)}" for s in v)
                lines.append(f'    "subteams": [\n{subs}\n    ]')
            else:
                lines.append(f"    {json.dumps(k)}: {json.dumps(v)}")
        out.append("  {\n" + ",\n".join(lines) + "\n  }")
    return "[\n" + ",\n".join(out) + "\n]\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("names", nargs="*", help="only these tasks (default: all of scale.json)")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--check", action="store_true",
                      help="compare with specs/scale/scale.json; exit 1 on a mismatch")
    mode.add_argument("--write", action="store_true",
                      help="rewrite the computed fields of specs/scale/scale.json")
    ap.add_argument("--subworlds", type=Path, metavar="DIR",
                    help="write each sub-team's spec and world to DIR/<task>/<sub-team>.*")
    args = ap.parse_args(argv)
    try:
        entries = json.loads(LIST.read_text(encoding="utf-8"))
        known = {e["name"] for e in entries}
        unknown = [n for n in args.names if n not in known]
        if unknown:
            print(f"error: {LIST}: no task {', '.join(unknown)}\n"
                  f"hint: the tasks are {', '.join(sorted(known))}", file=sys.stderr)
            return 2
        bad: list[str] = []
        for i, e in enumerate(entries):
            if args.names and e["name"] not in args.names:
                continue
            got = compute(e, subworlds=args.subworlds)
            value = got.get("optimum", got.get("lower_bound"))
            print(f"{e['name']}: {got['agents']} agents, {got['grid']} grid, "
                  f"{got['blocked']} blocked, joint tuples {got['joint_tuples']:.3g}, "
                  f"{got['conjuncts']} conjuncts, {got['kind']} {value} ({got['how']})",
                  flush=True)
            bad += mismatches(e, got)
            entries[i] = entry_of(e, got)
    except TltlcError as exc:
        print(exc.render().splitlines()[0] if exc.hint is None else
              exc.render().splitlines()[0] + "\nhint: " + exc.hint, file=sys.stderr)
        return 2
    if args.write:
        LIST.write_text(dumps(entries), encoding="utf-8")
        print(f"wrote {LIST.relative_to(ROOT)}")
    if args.check:
        for line in bad:
            print(f"mismatch: {line}", file=sys.stderr)
        if bad:
            return 1
        print("scale.json agrees with the computed figures")
    return 0


if __name__ == "__main__":
    sys.exit(main())
