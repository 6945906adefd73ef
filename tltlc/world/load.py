"""Read world files (YAML) into the frozen :class:`~tltlc.world.model.World`.

The file goes through the positioned YAML layer (:mod:`tltlc.positioned`): it is composed
with PyYAML's *safe* loader into a node tree, and the Python values are built from the
nodes, so that every value remembers its line and its YAML path (``agents.r2.start``). This
also lets us reject duplicate mapping keys, which ``yaml.safe_load`` silently resolves by
keeping the last one. The keys of every mapping and the type of every scalar come from the
declared schema in :mod:`tltlc.world.schema`, the table ``tltlc/schemas/world.schema.json``
is generated from; the checks that depend on the graph are here.

Every mistake is a :class:`~tltlc.errors.WorldError` located at ``file:line`` whose message
starts with the YAML path of the offending value and which carries a ``hint``. The format is
described in ``docs/world.md``.
"""

from __future__ import annotations

import re
import unicodedata
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import TltlcError, WorldError
from ..positioned import Document, Node, child, describe, did_you_mean, listing, raising
from ..schema import ListOf, Type, check_keys
from .graph import reachable_from
from .model import Agent, Graph, Request, World
from .schema import (
    ACTIONS,
    AGENT,
    CONSTANTS,
    DEFAULT_CONSTANTS,
    DYNAMICS,
    FORMAT,
    GENERAL_GRAPH,
    GRID,
    GRID_GRAPH,
    KEYWORDS,
    MAX_NAME,
    MAX_WORLD_NAME,
    NAME_PATTERN,
    PAIR,
    REQUEST,
    VERSION,
    VERTEX_LIST,
    WORLD,
)

# the lists of a world file, as its schema declares them (their items: the schema's too)
WALLS = GRID_GRAPH.fields["walls"].type
BLOCKED = GRID_GRAPH.fields["blocked"].type
EDGES = GENERAL_GRAPH.fields["edges"].type
SERVICES = AGENT.fields["services"].type

__all__ = ["ACTIONS", "DEFAULT_CONSTANTS", "FORMAT", "KEYWORDS", "MAX_NAME", "MAX_VERTICES",
           "MAX_WORLD_NAME", "VERSION", "WorldWarning", "load_world", "load_world_text"]

# `in(any, zone)`: the agent argument that stands for "some agent" (no agent may be named so)
ANY_AGENT = "any"


class WorldWarning(UserWarning):
    """A world file that loads but says something its author may not mean (a request with
    several owners and no ``serve`` key). The CLI prints it as one line on stderr."""

MAX_VERTICES = 100_000
_NAME = re.compile(NAME_PATTERN + r"\Z")
# the Unicode controls that reorder or hide text (bidirectional overrides and isolates)
_BIDI = frozenset("\u200e\u200f\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069")
_ERROR = raising(WorldError)
_NOUN, _DOCS = "world file", "docs/world.md"


def _unprintable(ch: str) -> bool:
    """A control character (tab and newline included) or a bidirectional control."""
    return unicodedata.category(ch) == "Cc" or ch in _BIDI


def _short(text: str, limit: int = 24) -> str:
    return text if len(text) <= limit else text[:limit] + "..."


# ------------------------------------------------------------------------------ API


def _list(t: Type) -> ListOf:
    """A list type of the world schema (declared as one)."""
    assert isinstance(t, ListOf)
    return t


def load_world(path: str | Path) -> World:
    """Read and check a world file; every problem is a :class:`WorldError`."""
    return _Loader(Document.from_file(path, _ERROR, noun=_NOUN, docs=_DOCS)).world()


def load_world_text(text: str, path: str = "<world>") -> World:
    """Check a world given as YAML text; ``path`` names it in error messages."""
    return _Loader(Document(text, str(path), _ERROR, noun=_NOUN, docs=_DOCS)).world()


# --------------------------------------------------------------------------- loader


class _Loader:
    def __init__(self, doc: Document):
        self.doc = doc
        self.path = doc.path
        self.notes: list[str] = []   # the WorldWarning texts, given once the world loads

    # -- errors (the positioned layer's, raising WorldError)
    def fail(self, line: int | None, ypath: str | None, message: str, hint: str) -> TltlcError:
        return self.doc.fail(line, ypath, message, hint)

    def fail_at(self, y: Node, message: str, hint: str) -> TltlcError:
        return self.doc.fail_at(y, message, hint)

    def expect(self, y: Node, kind: str, what: str, hint: str) -> None:
        self.doc.expect(y, kind, what, hint)

    def name(self, key: str, parent: Node, what: str) -> str:
        """Check an agent/request name: usable as an argument in a spec."""
        line = parent.key_lines[key]
        if len(key) > MAX_NAME:
            raise self.fail(line, child(parent.path, _short(key)),
                            f"the {what} name is {len(key)} characters long",
                            f"names have at most {MAX_NAME} characters")
        path = child(parent.path, key)
        if not _NAME.match(key):
            raise self.fail(line, path, f"{key!r} is not a valid {what} name",
                            "names start with a letter or '_' and contain only letters, digits "
                            "and '_', so that specs can use them (e.g. go(s1))")
        if key in KEYWORDS:
            raise self.fail(line, path, f"{key!r} is a TLTL keyword and cannot name "
                            f"{'an' if what[0] in 'aeiou' else 'a'} {what}",
                            "choose another name, e.g. s1 or r1")
        return key

    # -------------------------------------------------------------------- the world
    def world(self) -> World:
        doc = self.doc
        root = doc.root()
        if root is None:
            raise self.fail(1, "", "the file is empty",
                            "a world file starts with `format: tltlc.world` and `version: 1` "
                            "(see docs/world.md)")
        self.expect(root, "map", "a mapping", "a world file is a mapping that starts with "
                    "`format: tltlc.world` and `version: 1`")
        top = root.value
        # the format and its version first: a file of another kind fails on them
        if "format" not in top:
            raise self.fail_at(root, "missing key 'format'",
                               "a world file starts with `format: tltlc.world`")
        WORLD.fields["format"].check(doc, top["format"])
        if "version" not in top:
            raise self.fail_at(root, "missing key 'version'", f"add `version: {VERSION}`")
        WORLD.fields["version"].check(doc, top["version"])
        WORLD.keys(doc, root, "a world file", "",
                   f"a world file needs: {', '.join(WORLD.required)} (see docs/world.md)")

        name = Path(self.path).stem or "world"
        if "name" in top:
            name = WORLD.fields["name"].check(doc, top["name"])
            if not name.strip():
                raise self.fail_at(top["name"], "the name is empty", "write a short name")
            bad = next((ch for ch in name if _unprintable(ch)), None)
            if bad is not None:
                raise self.fail_at(top["name"], f"the name contains the control character "
                                   f"U+{ord(bad):04X}", "write the name on one line, in "
                                   "printable characters")
        horizon = WORLD.fields["horizon"].check(doc, top["horizon"])
        actions = WORLD.fields["actions"].default
        if "actions" in top:
            actions = WORLD.fields["actions"].check(doc, top["actions"])
        consts = dict(DEFAULT_CONSTANTS)
        if "constants" in top:
            for key, vy in CONSTANTS.keys(doc, top["constants"], "constants",
                                          "{go: 0.5, do: 1.0}").items():
                consts[key] = CONSTANTS.fields[key].check(doc, vy)

        dynamics = dict(DYNAMICS.defaults)
        if "dynamics" in top:
            for key, vy in DYNAMICS.keys(doc, top["dynamics"], "dynamics",
                                         "{slip: 0.1, fail: 0.05}").items():
                dynamics[key] = DYNAMICS.fields[key].check(doc, vy)

        graph = self.graph(top["graph"])
        requests = self.requests(top["requests"], graph)
        agents = self.agents(top["agents"], graph, requests, dynamics)
        zones = self.zones(top["zones"], graph, requests, agents) if "zones" in top else []
        world = self.finish(name, graph, requests, agents, horizon, actions, consts, zones)
        for note in self.notes:   # only for a world that loads: an error is the one line
            warnings.warn(WorldWarning(note), stacklevel=3)
        return world

    # ------------------------------------------------------------------------- graph
    def graph(self, gy: Node) -> _GraphInfo:
        # a grid graph or a general one (the schema's oneOf): the keys of either
        g = check_keys(self.doc, gy, (), (*GRID_GRAPH.fields, *GENERAL_GRAPH.fields),
                       "the graph",
                       "{grid: {rows: 5, cols: 5}} or {vertices: [a, b], edges: [[a, b]]}")
        if "grid" in g and "vertices" in g:
            raise self.fail(gy.key_lines["vertices"], child(gy.path, "vertices"),
                            "a graph is either a grid or a list of vertices, not both",
                            "remove `grid` or `vertices` (with its `edges`)")
        if "grid" in g:
            if "edges" in g:
                raise self.fail(gy.key_lines["edges"], child(gy.path, "edges"),
                                "edges only apply to general graphs",
                                "a grid has its 4-neighbour edges; remove edges with `walls`")
            return self.grid(g["grid"], g.get("walls"), g.get("blocked"))
        if "vertices" in g:
            for key, hint in (("walls", "leave the edge out of `edges`"),
                              ("blocked", "leave the vertex out of `vertices`")):
                if key in g:
                    raise self.fail(gy.key_lines[key], child(gy.path, key),
                                    f"{key} only apply to grid graphs", hint)
            return self.general(g["vertices"], g.get("edges"))
        raise self.fail_at(gy, "missing key 'grid' or 'vertices'",
                           "write grid: {rows: 5, cols: 5}, or vertices: [...] and edges: [...]")

    def grid(self, y: Node, walls: Node | None, blocked: Node | None) -> _GraphInfo:
        dims = GRID.keys(self.doc, y, "a grid", "{rows: 5, cols: 5}")
        rows = GRID.fields["rows"].check(self.doc, dims["rows"])
        cols = GRID.fields["cols"].check(self.doc, dims["cols"])
        if rows * cols > MAX_VERTICES:
            raise self.fail_at(y, f"a {rows}x{cols} grid has more than {MAX_VERTICES} cells",
                               "use a smaller grid")
        info = _GraphInfo(labels=[str(v) for v in range(rows * cols)], grid=(rows, cols))
        info.lookup = {lab: i for i, lab in enumerate(info.labels)}
        n = rows * cols
        removed: set[frozenset[int]] = set()
        if walls is not None:
            first: dict[frozenset[int], int] = {}
            for wy in _list(WALLS).nodes(self.doc, walls, "a list of walls",
                                         "write walls: [[7, 12], [8, 13]]"):
                cells = _list(_list(WALLS).items).nodes(
                    self.doc, wy, "a pair of cells",
                    "a wall is written [a, b] with two neighbouring cells")
                a, b = (self.grid_vertex(c, info) for c in cells)
                (ra, ca), (rb, cb) = divmod(a, cols), divmod(b, cols)
                if abs(ra - rb) + abs(ca - cb) != 1:
                    raise self.fail_at(wy, f"cells {a} and {b} are not neighbours",
                                       "a wall removes the edge between two 4-neighbour cells "
                                       f"(same row and columns one apart, or same column and "
                                       f"rows one apart: ids differing by 1 or by {cols})")
                key = frozenset((a, b))
                if key in first:
                    raise self.fail_at(wy, f"duplicate wall [{a}, {b}] (first on line "
                                       f"{first[key]})", "remove one of them")
                first[key] = wy.line
                removed.add(key)
        present = [True] * n
        if blocked is not None:
            seen: dict[int, int] = {}
            for by in _list(BLOCKED).nodes(self.doc, blocked, "a list of cells",
                                           "write blocked: [13, 14]"):
                v = self.grid_vertex(by, info)
                if v in seen:
                    raise self.fail_at(by, f"cell {v} is blocked twice (first on line "
                                       f"{seen[v]})", "remove one of them")
                seen[v] = by.line
                present[v] = False
        info.present = present
        nbrs: list[tuple[int | None, ...]] = []
        for v in range(n):
            r, c = divmod(v, cols)
            cand = (v - cols if r > 0 else None, v + 1 if c < cols - 1 else None,
                    v + cols if r < rows - 1 else None, v - 1 if c > 0 else None)
            nbrs.append(tuple(
                w if (w is not None and present[v] and present[w]
                      and frozenset((v, w)) not in removed) else None
                for w in cand))
        info.neighbors = nbrs
        return info

    def general(self, vy: Node, ey: Node | None) -> _GraphInfo:
        items = VERTEX_LIST.nodes(self.doc, vy, "a list of vertex names",
                                  "write vertices: [a, b, c]",
                                  empty=("the graph has no vertices", "list at least one vertex"))
        if len(items) > MAX_VERTICES:
            raise self.fail_at(vy, f"more than {MAX_VERTICES} vertices", "use a smaller graph")
        labels: list[str] = []
        lookup: dict[str, int] = {}
        lines: list[int] = []
        for y in items:
            v = y.value
            ok = y.kind == "scalar" and not isinstance(v, bool) and (
                (isinstance(v, int) and v >= 0) or (isinstance(v, str) and bool(_NAME.match(v))))
            if not ok:
                raise self.fail_at(y, f"expected a vertex name, got {describe(y)}",
                                   "vertex names are names (letters, digits, '_', starting with "
                                   "a letter) or whole numbers >= 0")
            label = str(v)
            if len(label) > MAX_NAME:
                raise self.fail_at(y, f"the vertex name {_short(label)!r} is {len(label)} "
                                   "characters long", f"names have at most {MAX_NAME} characters")
            if label in KEYWORDS:
                raise self.fail_at(y, f"{label!r} is a TLTL keyword and cannot name a vertex",
                                   "choose another name")
            if label in lookup:
                raise self.fail_at(y, f"duplicate vertex {label!r} (first on line "
                                   f"{lines[lookup[label]]})", "vertex names must be distinct")
            lookup[label] = len(labels)
            labels.append(label)
            lines.append(y.line)
        info = _GraphInfo(labels=labels, grid=None, present=[True] * len(labels), lookup=lookup)
        info.vertex_lines = dict(zip(labels, lines, strict=True))
        adj: list[set[int]] = [set() for _ in labels]
        if ey is not None:
            first: dict[frozenset[int], int] = {}
            for y in _list(EDGES).nodes(self.doc, ey, "a list of edges",
                                        "write edges: [[a, b], [b, c]]"):
                ends = PAIR.nodes(self.doc, y, "a pair of vertices",
                                  "an edge is written [a, b] (undirected)")
                a, b = (self.general_vertex(c, info) for c in ends)
                if a == b:
                    raise self.fail_at(y, f"an edge from {labels[a]!r} to itself",
                                       "edges join two different vertices; staying put is "
                                       "always possible")
                key = frozenset((a, b))
                if key in first:
                    raise self.fail_at(y, f"duplicate edge [{labels[a]}, {labels[b]}] (first on "
                                       f"line {first[key]})", "edges are undirected; list each "
                                       "once")
                first[key] = y.line
                adj[a].add(b)
                adj[b].add(a)
        degree = max((len(s) for s in adj), default=0)
        info.neighbors = [tuple(sorted(s)) + (None,) * (degree - len(s)) for s in adj]
        return info

    def grid_vertex(self, y: Node, info: _GraphInfo) -> int:
        rows, cols = info.grid  # type: ignore[misc]
        v = y.value
        if y.kind != "scalar" or isinstance(v, bool) or not isinstance(v, int):
            raise self.fail_at(y, f"expected a vertex number, got {describe(y)}",
                               f"grid vertices are numbers 0..{rows * cols - 1} "
                               "(row * cols + col, row 0 on top)")
        if not 0 <= v < rows * cols:
            raise self.fail_at(y, f"vertex {v} is not in the {rows}x{cols} grid",
                               f"grid vertices are numbered 0..{rows * cols - 1} "
                               "(row * cols + col, row 0 on top)")
        return v

    def general_vertex(self, y: Node, info: _GraphInfo) -> int:
        v = y.value
        if y.kind != "scalar" or isinstance(v, bool) or not isinstance(v, int | str):
            raise self.fail_at(y, f"expected a vertex name, got {describe(y)}",
                               f"the vertices are: {listing(info.labels)}")
        idx = info.lookup.get(str(v))
        if idx is None:
            raise self.fail_at(y, f"unknown vertex {str(v)!r}",
                               f"{did_you_mean(str(v), info.labels)}the vertices are: "
                               f"{listing(info.labels)}")
        return idx

    def vertex(self, y: Node, info: _GraphInfo, what: str) -> int:
        """A vertex that must be present (not a blocked cell)."""
        v = self.grid_vertex(y, info) if info.grid else self.general_vertex(y, info)
        if not info.present[v]:
            raise self.fail_at(y, f"vertex {v} is blocked", f"{what} cannot be on a blocked "
                               "cell; move it or unblock the cell")
        return v

    def vertex_list(self, y: Node, info: _GraphInfo, what: str, example: str) -> list[int]:
        items = VERTEX_LIST.nodes(self.doc, y, "a list of vertices", f"write {example}",
                                  empty=("the list is empty",
                                         f"list at least one vertex, e.g. {example}"))
        out: list[int] = []
        seen: dict[int, int] = {}
        for item in items:
            v = self.vertex(item, info, what)
            if v in seen:
                raise self.fail_at(item, f"duplicate vertex {info.labels[v]} (first on line "
                                   f"{seen[v]})", "list each vertex once")
            seen[v] = item.line
            out.append(v)
        return out

    # ---------------------------------------------------------------------- requests
    def requests(self, ry: Node, info: _GraphInfo) -> list[_RequestInfo]:
        self.expect(ry, "map", "a mapping of request names", "write requests: {s1: {at: [21]}}")
        out: list[_RequestInfo] = []
        for key, y in ry.value.items():
            name = self.name(key, ry, "request")
            if key in info.lookup and info.grid is None:
                raise self.fail(ry.key_lines[key], child(ry.path, key),
                                f"the name {key!r} is already a vertex (line "
                                f"{info.vertex_lines[key]})",
                                "a spec could not tell them apart in dist(r, x); rename one")
            body = REQUEST.keys(self.doc, y, f"request {name}", "{at: [21]}")
            at = self.vertex_list(body["at"], info, "a request", "at: [21]")
            serve = (REQUEST.fields["serve"].check(self.doc, body["serve"]) if "serve" in body
                     else None)
            out.append(_RequestInfo(name, at, ry.key_lines[key], body["at"], serve))
        return out

    # ------------------------------------------------------------------------- zones
    def zones(self, zy: Node, info: _GraphInfo, requests: list[_RequestInfo],
              agents: list[_AgentInfo]) -> list[tuple[str, list[int]]]:
        self.expect(zy, "map", "a mapping of zone names", "write zones: {hazard: [14, 21]}")
        taken = {r.name: ("a request", r.line) for r in requests}
        taken.update({a.name: ("an agent", a.line) for a in agents})
        out: list[tuple[str, list[int]]] = []
        for key, y in zy.value.items():
            name = self.name(key, zy, "zone")
            line, path = zy.key_lines[key], child(zy.path, key)
            if key == ANY_AGENT:
                raise self.fail(line, path, f"{key!r} cannot name a zone",
                                f"`{ANY_AGENT}` stands for some agent in in({ANY_AGENT}, zone); "
                                "choose another name")
            if key in taken:
                kind, at = taken[key]
                raise self.fail(line, path, f"the name {key!r} is already {kind} (line {at})",
                                "zones, agents and requests need distinct names")
            if key in info.lookup and info.grid is None:
                raise self.fail(line, path, f"the name {key!r} is already a vertex (line "
                                f"{info.vertex_lines[key]})",
                                "zones and vertices need distinct names")
            out.append((name, self.vertex_list(y, info, "a zone's vertex", "hazard: [14, 21]")))
        return out

    # ------------------------------------------------------------------------ agents
    def agents(self, ay: Node, info: _GraphInfo, requests: list[_RequestInfo],
               dynamics: dict[str, float]) -> list[_AgentInfo]:
        self.expect(ay, "map", "a mapping of agent names",
                    "write agents: {r1: {start: 4, services: [s1]}}")
        if not ay.value:
            raise self.fail_at(ay, "there are no agents", "add at least one agent, e.g. "
                               "r1: {start: 4, services: [s1]}")
        req_index = {r.name: i for i, r in enumerate(requests)}
        req_line = {r.name: r.line for r in requests}
        out: list[_AgentInfo] = []
        for key, y in ay.value.items():
            name = self.name(key, ay, "agent")
            line = ay.key_lines[key]
            path = child(ay.path, key)
            if key == ANY_AGENT:
                raise self.fail(line, path, f"{key!r} cannot name an agent",
                                f"`{ANY_AGENT}` stands for some agent in in({ANY_AGENT}, zone); "
                                "choose another name, e.g. r1")
            if key in req_index:
                raise self.fail(line, path, f"the name {key!r} is already a request (line "
                                f"{req_line[key]})", "agents and requests need distinct names")
            if key in info.lookup and info.grid is None:
                raise self.fail(line, path, f"the name {key!r} is already a vertex (line "
                                f"{info.vertex_lines[key]})",
                                "agents and vertices need distinct names")
            body = AGENT.keys(self.doc, y, f"agent {name}", "{start: 4, services: [s1, s3]}")
            start = self.vertex(body["start"], info, "an agent's start")
            sy = body["services"]
            services: list[int] = []
            seen: dict[str, int] = {}
            for item in _list(SERVICES).nodes(self.doc, sy, "a list of request names",
                                              "write services: [s1, s3]"):
                if item.kind != "scalar" or not isinstance(item.value, str):
                    raise self.fail_at(item, f"expected a request name, got {describe(item)}",
                                       f"the requests are: {listing(req_index)}")
                if item.value not in req_index:
                    raise self.fail_at(item, f"unknown request {item.value!r}",
                                       f"{did_you_mean(item.value, list(req_index))}the "
                                       f"requests are: {listing(req_index)}")
                if item.value in seen:
                    raise self.fail_at(item, f"request {item.value!r} is listed twice (first on "
                                       f"line {seen[item.value]})", "list each request once")
                seen[item.value] = item.line
                services.append(req_index[item.value])
            if "reach" in body:
                reach = self.vertex_list(body["reach"], info, "a vertex of an agent's reach",
                                         "reach: [4, 9, 14]")
                if start not in reach:
                    raise self.fail_at(body["start"], f"the start {info.labels[start]} is not in "
                                       f"{name}'s reach",
                                       f"add {info.labels[start]} to agents.{name}.reach "
                                       f"(line {body['reach'].line}), or move the start")
            else:
                reach = [v for v in range(len(info.labels)) if info.present[v]]
            chance = {key: (AGENT.fields[key].check(self.doc, body[key]) if key in body
                            else dynamics[key]) for key in ("slip", "fail")}
            out.append(_AgentInfo(name, start, services, reach, line, chance["slip"],
                                  chance["fail"]))
        return out

    # ---------------------------------------------------------------- cross checks
    def finish(self, name: str, info: _GraphInfo, requests: list[_RequestInfo],
               agents: list[_AgentInfo], horizon: int, actions: str,
               consts: dict[str, float], zones: list[tuple[str, list[int]]]) -> World:
        owners: list[list[int]] = [[] for _ in requests]
        for i, a in enumerate(agents):
            for r in a.services:
                owners[r].append(i)
        for r, req in enumerate(requests):
            if not owners[r]:
                raise self.fail(req.line, f"requests.{req.name}", "no agent serves this request",
                                f"add {req.name} to the services of an agent, or remove it")
        reachable = [self.reachable(a, info) for a in agents]
        for r, req in enumerate(requests):
            spots = [set(req.at) & reachable[i] for i in owners[r]]
            where = ", ".join(info.labels[v] for v in req.at)
            names = listing((agents[i].name for i in owners[r]), 6)
            if not any(spots):
                starts = ", ".join(f"{agents[i].name} from {info.labels[agents[i].start]}"
                                   for i in owners[r])
                who = (f"its owner {names} cannot" if len(owners[r]) == 1
                       else f"none of its owners ({names}) can")
                raise self.fail(req.at_y.line, f"requests.{req.name}.at",
                                f"{who} reach it: no path to {where} ({starts})",
                                "check walls, blocked cells and the owners' reach lists, or "
                                "move the request")
            if len(owners[r]) > 1 and req.serve is None:
                self.notes.append(
                    f"warning: {self.path}:{req.line}: requests.{req.name}: {len(owners[r])} "
                    f"agents serve it ({names}) and it has no `serve` key, so all of them must "
                    "serve it together (serve: all); write `serve: all` to say so, or "
                    "`serve: any` for any one of them alone")
            if req.serve == "any":
                continue
            if not set.intersection(*spots):
                got = "; ".join(
                    f"{agents[i].name} reaches "
                    f"{', '.join(info.labels[v] for v in req.at if v in sp) or 'none'}"
                    for i, sp in zip(owners[r], spots, strict=True))
                raise self.fail(req.at_y.line, f"requests.{req.name}.at",
                                f"the shared request has no vertex that all its owners "
                                f"({names}) can reach ({got})",
                                "a shared request is served by all of its owners together at "
                                "one of its vertices; put one where every owner can get")
        graph = Graph(labels=tuple(info.labels), present=tuple(info.present),
                      neighbors=tuple(info.neighbors), grid=info.grid)
        return World(
            name=name,
            graph=graph,
            requests=tuple(Request(q.name, tuple(q.at), tuple(owners[r]), q.serve or "all")
                           for r, q in enumerate(requests)),
            agents=tuple(Agent(a.name, a.start, tuple(a.services), tuple(a.reach), a.slip,
                               a.fail) for a in agents),
            horizon=horizon,
            actions=actions,
            go=consts["go"],
            do=consts["do"],
            path=self.path,
            zones=tuple((z, tuple(vs)) for z, vs in zones),
        )

    @staticmethod
    def reachable(agent: _AgentInfo, info: _GraphInfo) -> set[int]:
        """Vertices the agent can reach from its start inside its reach."""
        return reachable_from(agent.start, info.neighbors, set(agent.reach))


@dataclass
class _GraphInfo:
    labels: list[str]
    grid: tuple[int, int] | None
    present: list[bool] = field(default_factory=list)
    lookup: dict[str, int] = field(default_factory=dict)
    neighbors: list[tuple[int | None, ...]] = field(default_factory=list)
    vertex_lines: dict[str, int] = field(default_factory=dict)


@dataclass
class _RequestInfo:
    name: str
    at: list[int]
    line: int
    at_y: Node
    serve: str | None = None   # None: no `serve` key (all)


@dataclass
class _AgentInfo:
    name: str
    start: int
    services: list[int]
    reach: list[int]
    line: int
    slip: float = 0.0
    fail: float = 0.0
