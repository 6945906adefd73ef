"""``tltlc check``: static findings about a spec, alone and in a world (docs/check.md).

Errors: the task is unsatisfiable (no final state is reachable in the FSPA), or the world
cannot realize it within the horizon (:func:`tltlc.product.plan.plan`).

Warnings: the task holds on every trace; a *vacuous* sub-formula — replacing it by a
constant leaves the language unchanged (minimal DFAs compared by a product search); a
non-atomic sub-formula that is vacuous *in the world* — no trajectory the world can produce
within the horizon is judged differently with it replaced (a search over (positions,
q_original, q_replaced)).

Infos: an atom that is vacuous in the world (guidance atoms such as ``go(s)`` are redundant
by design), atoms no trajectory makes true (or false), FSPA states no run reaches, no trap
(or none the world reaches), and the optimal makespan.

The checks that search the joint product of the world and the automaton (:data:`WORLD_CHECKS`)
run only where that search fits the memory limit: its estimate
(:func:`~tltlc.product.reach.world_search_parts`) is decided before anything of it is
allocated, and its levels as it grows. Where it does not fit, they are skipped, and one
warning (``world-checks-skipped``) says why and which; the checks of the automaton alone (and
the world's unreachable cells) still run (docs/performance.md, "Memory: every world search
behind the preflight").

Each sub-formula is judged once per source position: a definition used twice is one
position, and all its uses are replaced together. Both constants are tried, the classical
one first (``false`` where the sub-formula occurs positively, ``true`` where negatively;
both under ``<->`` or with uses of both polarities), then the other (the sub-formula is
implied wherever it matters, e.g. a conjunct that always holds). Sub-formulas inside a
reported one are judged, but a replacement with the same effect as one already reported
(the same formula after negation normal form: the operand of a reported negation, the
inside of a reported ``G``) is not reported again.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from ..automata.decomposed import refuse_product
from ..automata.fspa import DEFAULT_MAX_STATES as DEFAULT_FSPA_MAX_STATES
from ..automata.fspa import Fspa, compile_formula
from ..automata.nnf import NNF
from ..errors import CompileLimitError, PlanError
from ..logic import syntax as S
from ..logic.parse import deep_recursion
from ..logic.printer import predicate_text, to_text
from ..product.plan import plan
from ..product.reach import check_world_search, world_reach
from ..product.search import DEFAULT_MAX_STATES, DeltaTable, WorldGraph, world_graph
from ..resources import ResourceError, search_memory
from ..task import load_task
from ..world.graph import unreachable_text
from ..world.model import World
from ..world.predicates import BoundPredicates
from .equivalence import equivalent, reach_after_one, world_equivalent
from .report import SEVERITIES, Finding, exit_code, format_github, format_json, format_text
from .traces import prefix_verdicts, run_table, sample_world_traces

MAX_SITES = 10_000            # occurrences walked in the expanded formula

# the findings that need the joint search of the world and the automaton, in the order
# check makes them: what a skipped world search leaves out
WORLD_CHECKS = ("unrealizable", "makespan", "satisfied-at-start", "unreached-states",
                "trap-unreachable", "atom-never-true", "atom-always-true", "vacuous-in-world",
                "vacuous-atom-in-world")


# ------------------------------------------------------------------------ sites


@dataclass
class _Site:
    key: tuple
    node: S.Formula
    paths: list[tuple[int, ...]]
    polarity: set[bool]
    depth: int
    order: int


def _key(f: S.Formula, path: tuple[int, ...]) -> tuple:
    sp = f.span
    if sp is None:
        return ("path", path)
    return (sp.line, sp.column, sp.end_line, sp.end_column, type(f).__name__)


def _sites(formula: S.Formula) -> list[_Site]:
    """Every source position of a sub-formula (the root excluded), with all its
    occurrences in the expanded formula and the polarities they have."""
    out: dict[tuple, _Site] = {}
    stack: list[tuple[S.Formula, tuple[int, ...], frozenset[bool]]] = [
        (formula, (), frozenset([True]))]
    count = 0
    while stack:
        f, path, pol = stack.pop()
        count += 1
        if count > MAX_SITES:
            raise PlanError(f"the expanded formula has more than {MAX_SITES} sub-formula "
                            "occurrences; the vacuity check gives up",
                            hint="definitions used many times multiply occurrences")
        if path:
            k = _key(f, path)
            site = out.get(k)
            if site is None:
                site = out[k] = _Site(k, f, [], set(), len(path), len(out))
            site.paths.append(path)
            site.polarity |= pol
            site.depth = min(site.depth, len(path))
        kids = S.children(f)
        flipped = frozenset(not p for p in pol)
        both = frozenset([True, False])
        for i in range(len(kids) - 1, -1, -1):
            if isinstance(f, S.Not) or (isinstance(f, S.Implies) and i == 0):
                p = flipped
            elif isinstance(f, (S.Iff, S.Xor)):
                p = both
            else:
                p = pol
            stack.append((kids[i], path + (i,), p))
    return sorted((s for s in out.values() if not isinstance(s.node, S.Const)),
                  key=lambda s: (s.depth, s.order))


def _replace(formula: S.Formula, key: tuple, value: bool) -> S.Formula:
    """``formula`` with every occurrence of the sub-formula at ``key`` replaced by a constant."""

    deep_recursion()
    memo: dict[tuple[int, tuple[int, ...] | None], S.Formula] = {}
    by_path = key[0] == "path"

    def go(f: S.Formula, path: tuple[int, ...]) -> S.Formula:
        mk = (id(f), path if by_path else None)
        r = memo.get(mk)
        if r is not None:
            return r
        if _key(f, path) == key:
            r = S.Const(value, f.span)
        else:
            kids = S.children(f)
            new = [go(c, path + (i,)) for i, c in enumerate(kids)]
            if all(a is b for a, b in zip(new, kids, strict=True)):
                r = f
            elif isinstance(f, S.UNARY):
                r = dataclasses.replace(f, operand=new[0])  # type: ignore[arg-type]
            else:
                r = dataclasses.replace(f, left=new[0], right=new[1])  # type: ignore[arg-type]
        memo[mk] = r
        return r

    return go(formula, ())


# ------------------------------------------------------------------------- check


def _text_of(spec: S.Spec, f: S.Formula) -> str:
    sp = f.span
    if sp is not None and spec.source and sp.line == sp.end_line:
        lines = spec.source.split("\n")
        if 0 < sp.line <= len(lines):
            return lines[sp.line - 1][sp.column - 1: sp.end_column - 1]
    text = to_text(f)
    return text if len(text) <= 80 else text[:77] + "..."


def _where(f: S.Formula | None) -> dict:
    sp = f.span if f is not None else None
    if sp is None:
        return {}
    return {"line": sp.line, "column": sp.column, "end_line": sp.end_line,
            "end_column": sp.end_column}


def check(spec: S.Spec, world: World, fspa: Fspa | None = None, *,
          max_states: int = DEFAULT_MAX_STATES,
          fspa_max_states: int = DEFAULT_FSPA_MAX_STATES,
          predicates: BoundPredicates | None = None) -> list[Finding]:
    """All findings about ``spec`` (parsed, definitions expanded) in ``world``, errors first.
    ``max_states`` bounds each world search (:class:`~tltlc.errors.PlanError` when the
    planner or the world graph exceeds it); ``fspa_max_states`` each automaton built.
    ``predicates``: the automaton's predicates bound to ``world`` (a Task's), else bound
    here."""
    c = _Checker(spec, world, fspa, max_states, fspa_max_states, predicates)
    unsat, valid = c.automaton_findings()
    realizable = False
    if c.graph is not None:
        try:
            realizable = c.world_findings(unsat, valid)
            c.atom_findings()
        except ResourceError as err:   # a level of the search would not fit
            c.skip_world(err, stopped=True)
            realizable = False
    else:
        c.world_alone_findings()
    if not (unsat or valid):
        c.vacuity_findings(realizable)
    return _sorted(c.findings)


class _Checker:
    """The state one :func:`check` shares between its kinds of findings."""

    def __init__(self, spec: S.Spec, world: World, fspa: Fspa | None, max_states: int,
                 fspa_max_states: int, predicates: BoundPredicates | None = None):
        self.spec, self.world = spec, world
        self.fspa = fspa if fspa is not None else compile_formula(spec.formula, fspa_max_states)
        self.max_states, self.fspa_max_states = max_states, fspa_max_states
        self.wname = f"world {world.name!r}"
        self.H = world.horizon
        self.findings: list[Finding] = []
        self.top = _where(spec.formula)
        self.constant_atoms: dict[str, bool] = {}
        self.sites = _sites(spec.formula)
        self.limit_hit = 0
        self.skipped: str | None = None   # why the world checks were skipped
        self.checked: set[str] = set()    # the WORLD_CHECKS made (found or not)
        self.graph: WorldGraph | None = None
        try:   # the joint search's estimate, before anything of it is allocated
            with search_memory():
                check_world_search(world, self.fspa.num_states, "tltlc check",
                                   max_states=max_states)
                self.graph = world_graph(world, self.fspa, predicates, max_states=max_states)
        except ResourceError as err:
            self.skip_world(err)

    def skip_world(self, err: ResourceError, stopped: bool = False) -> None:
        """Leave out the checks that search the joint product (:data:`WORLD_CHECKS`): one
        warning that names the estimate, the limit and the checks left out (``stopped``:
        the search was refused as it grew, after the findings made so far)."""
        self.skipped = err.message
        left = [c for c in WORLD_CHECKS if c not in self.checked]
        how = "stopped as it grew" if stopped else "skipped"
        hint = f" ({err.hint})" if err.hint else ""
        self.add("warning", "world-checks-skipped", f"the checks that search the joint "
                 f"product of {self.wname} and the automaton were {how}: {err.message}"
                 f"{hint}; not checked: {', '.join(left)}")

    def add(self, severity: str, code: str, message: str, where: dict | None = None,
            **kw) -> None:
        self.findings.append(Finding(severity, code, message, self.spec.path,
                                     **(self.top if where is None else where), **kw))

    # ------------------------------------------------------------ the automaton alone
    def automaton_findings(self) -> tuple[bool, bool]:
        """(unsatisfiable, valid)."""
        fspa = self.fspa
        after = reach_after_one(fspa)
        unsat = not any(fspa.states[q].final for q in after)
        valid = all(fspa.states[q].final for q in after)
        if unsat:
            self.add("error", "unsatisfiable", "the task is unsatisfiable: no trace reaches a "
                     "final state of its automaton")
        elif valid:
            self.add("warning", "valid", "the task holds on every trace: its automaton "
                     "accepts whatever happens")
        return unsat, valid

    # ------------------------------------------------------------------- the world
    def world_alone_findings(self) -> None:
        """What is found without the joint search: the world's unreachable cells, and an
        automaton without a trap."""
        cells = unreachable_text(self.world)
        if cells is not None:
            self.add("warning", "unreachable-cells", f"{self.wname}: {cells}")
        if self.fspa.trap is None:
            self.add("info", "no-trap", "the automaton has no trap: no trace is rejected for "
                     "good before it ends, so the trap penalty of the rewards never applies")

    def world_findings(self, unsat: bool, valid: bool = False) -> bool:
        """Realizability, unreached states, the trap; returns whether it is realizable."""
        fspa, wname, H, ms = self.fspa, self.wname, self.H, self.max_states
        assert self.graph is not None
        self.world_alone_findings()
        realizable = False
        if not unsat:
            p = plan(self.world, fspa, max_states=ms, graph=self.graph)
            realizable = p.realizable
            if not p.realizable:
                self.add("error", "unrealizable", f"the task is not realizable in {wname} "
                         f"within the horizon ({H} steps): {p.reason}")
            else:
                self.add("info", "makespan", f"{wname} realizes the task in {p.makespan} "
                         f"steps at best (horizon {H})")
                if p.makespan == 0 and not valid:
                    self.add("warning", "satisfied-at-start", f"the task is already "
                             f"satisfied at the start in {wname}: the first state x_0 drives "
                             "the automaton into a final state, so every episode succeeds "
                             "before a step and there is nothing to train")
            self.checked.update(("unrealizable", "makespan", "satisfied-at-start"))
        reach = world_reach(self.world, fspa, max_states=ms, graph=self.graph)
        self.checked.update(("unreached-states", "trap-unreachable", "atom-never-true",
                             "atom-always-true"))
        unreached = [s.id for s in fspa.states if s.id not in reach.states]
        if unreached:
            self.add("info", "unreached-states", f"{len(unreached)} of {fspa.num_states} "
                     f"automaton states are reached by no run in {wname} within the horizon: "
                     + ", ".join(map(str, unreached)))
        if fspa.trap is not None and fspa.trap not in reach.states:
            self.add("info", "trap-unreachable", f"no run in {wname} reaches the trap (state "
                     f"{fspa.trap}) within the horizon")
        letters = reach.letters
        for j, name in enumerate(self.graph.predicates):
            col = letters[:, j]
            if not col.any():
                self.constant_atoms[name] = False
            elif col.all():
                self.constant_atoms[name] = True
        return realizable

    def atom_findings(self) -> None:
        """Atoms the world never makes true (or never false)."""
        for s in self.sites:
            if isinstance(s.node, (S.Atom, S.Compare)):
                name = predicate_text(s.node)
                if name in self.constant_atoms:
                    v = self.constant_atoms[name]
                    text = _text_of(self.spec, s.node)
                    self.add("info", "atom-never-true" if not v else "atom-always-true",
                             f"`{text}` is {'never' if not v else 'always'} true on the "
                             f"trajectories of {self.wname} within the horizon",
                             _where(s.node), subformula=text, replacement=v)

    # --------------------------------------------------------------------- vacuity
    def vacuity_findings(self, world_checks: bool) -> None:
        """Each subformula replaced by true and by false: vacuous in logic (same language)
        or, where the task is realizable, in the world (same verdicts on its trajectories)."""
        if not world_checks and self.skipped is None:   # (else world-checks-skipped says)
            self.add("info", "world-vacuity-skipped", "the world vacuity checks are skipped: "
                     f"the task is not realizable in {self.wname}")
        world_checks = world_checks and self.graph is not None and self.skipped is None
        self.world_checks = world_checks
        self.nnf = NNF({a: i for i, a in enumerate(S.predicates(self.spec.formula))})
        self.root_id = self.nnf.of(self.spec.formula)
        self.compiled: dict[int, Fspa | None] = {}    # NNF id -> automaton (None: too big)
        self.logic_same: dict[int, bool] = {}         # NNF id -> same language as the task
        self.world_same: dict[int, bool | None] = {}  # NNF id -> same verdicts on the world
        self.screened: dict[int, bool] = {}
        self.reported: set[int] = set()               # NNF ids of reported replacements
        self.base_table = (DeltaTable(self.fspa, self.graph.predicates)
                           if world_checks and self.graph is not None else None)
        self.samples = self._samples() if world_checks else None
        for s in self.sites:
            self._site(s)
        if self.limit_hit:
            self.add("info", "search-limit", f"{self.limit_hit} vacuity checks were left "
                     "undecided: their automaton or world search exceeded the state limit "
                     "(--max-states) or the memory limit")

    def _samples(self) -> tuple[np.ndarray, np.ndarray] | None:
        """World trajectories on which the task's verdicts are known: a replacement that
        changes one of them is neither vacuous in logic nor in the world, without building
        its DFA."""
        g, t = self.graph, self.base_table
        assert g is not None and t is not None
        try:
            letters_ids = sample_world_traces(g, t, self.H, max_states=self.max_states)
            t.extend(g.letter_truth)
            return g.letter_truth[letters_ids], run_table(t, letters_ids)
        except (PlanError, ResourceError):   # past --max-states, or over the memory limit
            return None

    def _refuted(self, nid: int, g: S.Formula) -> bool:
        if nid not in self.screened:
            self.screened[nid] = self.samples is not None and self.graph is not None and \
                bool(np.any(prefix_verdicts(g, self.samples[0], self.graph.predicates)
                            != self.samples[1]))
        return self.screened[nid]

    def _automaton(self, nid: int, g: S.Formula) -> Fspa | None:
        if nid not in self.compiled:
            try:
                self.compiled[nid] = compile_formula(g, self.fspa_max_states)
            except CompileLimitError:
                self.compiled[nid] = None
                self.limit_hit += 1
        return self.compiled[nid]

    def _same_language(self, nid: int, g: S.Formula) -> bool:
        if nid not in self.logic_same:
            a = self._automaton(nid, g)
            self.logic_same[nid] = nid == self.root_id or (a is not None
                                                          and equivalent(self.fspa, a))
        return self.logic_same[nid]

    def _same_in_world(self, nid: int, g: S.Formula) -> bool:
        if nid not in self.world_same:
            a = self._automaton(nid, g)
            r: bool | None = None
            if a is not None and self.graph is not None and self.base_table is not None:
                try:
                    r = world_equivalent(self.graph, self.base_table,
                                         DeltaTable(a, self.graph.predicates), self.H,
                                         self.max_states)
                except (PlanError, ResourceError):   # --max-states, or the memory limit
                    self.limit_hit += 1
            self.world_same[nid] = r
        return bool(self.world_same[nid])

    def _site(self, s: _Site) -> None:
        order = (True, False) if s.polarity == {False} else (False, True)
        # a replacement with the same effect as one already reported adds nothing (the
        # operand of a reported negation, the inside of a reported `G`, ...)
        variants = []
        for c in order:
            g = _replace(self.spec.formula, s.key, c)
            nid = self.nnf.of(g)
            if nid not in self.reported and not self._refuted(nid, g):
                variants.append((c, g, nid))
        if not variants:
            return
        text = _text_of(self.spec, s.node)
        is_atom = isinstance(s.node, (S.Atom, S.Compare))
        hit = next(((c, nid) for c, g, nid in variants if self._same_language(nid, g)), None)
        if hit is not None:
            self.add("warning", "vacuous", f"`{text}` is vacuous: replacing it by "
                     f"{str(hit[0]).lower()} leaves the language of the task unchanged",
                     _where(s.node), subformula=text, replacement=hit[0])
            self.reported.add(hit[1])
            return
        if not self.world_checks:
            return
        if is_atom and predicate_text(s.node) in self.constant_atoms:  # type: ignore[arg-type]
            return  # already reported as never / always true
        hit = next(((c, nid) for c, g, nid in variants if self._same_in_world(nid, g)), None)
        if hit is None:
            return
        word = str(hit[0]).lower()
        self.reported.add(hit[1])
        if is_atom:
            self.add("info", "vacuous-atom-in-world", f"`{text}` is redundant in "
                     f"{self.wname}: replacing it by {word} changes the verdict on no "
                     "trajectory within the horizon", _where(s.node), subformula=text,
                     replacement=hit[0])
        else:
            self.add("warning", "vacuous-in-world", f"`{text}` is vacuous in {self.wname}: "
                     f"replacing it by {word} changes the verdict on no trajectory within "
                     f"the horizon ({self.H} steps)", _where(s.node), subformula=text,
                     replacement=hit[0])


def _sorted(findings: list[Finding]) -> list[Finding]:
    rank = {s: i for i, s in enumerate(SEVERITIES)}
    return sorted(findings, key=lambda f: (rank[f.severity], f.line or 0, f.column or 0,
                                           f.end_line or 0, f.end_column or 0, f.code))


FORMATS = ("text", "json", "github")


@dataclass(frozen=True)
class CheckReport:
    spec: S.Spec
    world: World
    fspa: Fspa
    findings: tuple[Finding, ...]
    seconds: float

    def render(self, fmt: str = "text") -> str:
        if fmt == "text":
            return format_text(self.findings, self.spec.source)
        if fmt == "json":
            return format_json(self.findings, spec_path=self.spec.path,
                               world_path=self.world.path)
        if fmt == "github":
            return format_github(self.findings)
        raise ValueError(f"unknown format {fmt!r}; expected one of {', '.join(FORMATS)}")

    def exit_code(self, strict: bool = False) -> int:
        return exit_code(self.findings, strict)


def check_files(spec_path: str, world_path: str, *, max_states: int = DEFAULT_MAX_STATES,
                fspa_max_states: int = DEFAULT_FSPA_MAX_STATES,
                stdin_text: str | None = None, decompose: str = "auto") -> CheckReport:
    """Read, parse, compile and check; every input problem is a TltlcError (exit code 2).
    A spec whose automaton is decomposed (``decompose``, :mod:`tltlc.automata.product`) is
    refused in one line: the checks search one automaton."""
    t0 = time.perf_counter()
    # unknown predicates: SpecError at their position
    task = load_task(spec_path, world_path, stdin_text=stdin_text,
                     fspa_max_states=fspa_max_states, decompose=decompose)
    world = task.need_world()
    fspa = refuse_product(task.fspa, "check searches the monolithic automaton",
                          task.spec_path)
    findings = check(task.spec, world, fspa, max_states=max_states,
                     fspa_max_states=fspa_max_states, predicates=task.predicates)
    return CheckReport(task.spec, world, fspa, tuple(findings), time.perf_counter() - t0)
