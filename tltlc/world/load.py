"""Read world files (YAML) into the frozen :class:`~tltlc.world.model.World`.

The file is composed with PyYAML's *safe* loader into a node tree, and the Python values
are built here from the nodes, so that every value remembers its line and its YAML path
(``agents.r2.start``). This also lets us reject duplicate mapping keys, which
``yaml.safe_load`` silently resolves by keeping the last one.

Every mistake is a :class:`~tltlc.errors.WorldError` located at ``file:line`` whose message
starts with the YAML path of the offending value and which carries a ``hint``. The format is
described in ``docs/world.md`` (JSON Schema: ``tltlc/schemas/world.schema.json``).
"""

from __future__ import annotations

import difflib
import math
import re
import unicodedata
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from yaml.constructor import ConstructorError, SafeConstructor

from ..errors import Location, WorldError
from .model import Agent, Graph, Request, World

FORMAT = "tltlc.world"
VERSION = 1
ACTIONS = ("neighbors", "vertices")
DEFAULT_CONSTANTS = {"go": 0.5, "do": 1.0}
MAX_VERTICES = 100_000

# the keywords of the TLTL grammar (tltlc.logic.parse.KEYWORDS): names that a spec could
# not use as a predicate argument
KEYWORDS = frozenset(
    "spec true false not and or implies iff next eventually always until then X F G U T".split()
)
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
MAX_NAME = 64  # agent, request and vertex names (they appear in predicates and pictures)
MAX_WORLD_NAME = 200  # a title; file names made from it are shorter still (tltlc.filenames)
# the Unicode controls that reorder or hide text (bidirectional overrides and isolates)
_BIDI = frozenset("\u200e\u200f\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069")


def _unprintable(ch: str) -> bool:
    """A control character (tab and newline included) or a bidirectional control."""
    return unicodedata.category(ch) == "Cc" or ch in _BIDI


def _short(text: str, limit: int = 24) -> str:
    return text if len(text) <= limit else text[:limit] + "..."

_TOP_REQUIRED = ("format", "version", "graph", "requests", "agents", "horizon")
_TOP_OPTIONAL = ("name", "actions", "constants")


# ------------------------------------------------------------------------------ API


def load_world(path: str | Path) -> World:
    """Read and check a world file; every problem is a :class:`WorldError`."""
    p = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise WorldError(f"cannot read the world file ({exc.strerror or exc})",
                         location=Location(p),
                         hint="check the path; a world file is YAML (see docs/world.md)") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise WorldError("the world file is not valid UTF-8", location=Location(p, line),
                         hint="save the file as UTF-8") from None
    return load_world_text(text, p)


def load_world_text(text: str, path: str = "<world>") -> World:
    """Check a world given as YAML text; ``path`` names it in error messages."""
    return _Loader(text, str(path)).world()


# --------------------------------------------------------------------- the node tree


@dataclass
class _Y:
    """A YAML value with its position: a mapping, a list or a scalar."""

    kind: str  # "map", "seq" or "scalar"
    value: Any  # dict[str, _Y] | list[_Y] | a scalar
    line: int  # 1-based line where the value starts
    path: str  # YAML path: "agents.r1.reach[2]" ("" for the document)
    raw: str | None = None  # a scalar's text as written
    key_lines: dict[str, int] = field(default_factory=dict)  # mappings: key -> its line


def _child(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _describe(y: _Y) -> str:
    if y.kind == "map":
        return "a mapping"
    if y.kind == "seq":
        return "a list"
    v = y.value
    if isinstance(v, bool):
        return f"the boolean {y.raw}"
    if v is None:
        return "nothing (null)"
    if isinstance(v, int):
        return f"the integer {v}"
    if isinstance(v, float):
        return f"the number {y.raw}"
    if isinstance(v, str):
        return f"the string {v!r}"
    return f"{y.raw!r} (read by YAML as a {type(v).__name__})"


def _listing(items: Iterable[str], limit: int = 12) -> str:
    items = list(items)
    if not items:
        return "(none)"
    if len(items) > limit:
        return ", ".join(items[:limit]) + f", ... ({len(items)} in all)"
    return ", ".join(items)


def _did_you_mean(word: str, choices: Sequence[str]) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1)
    return f"did you mean {close[0]!r}? " if close else ""


# --------------------------------------------------------------------------- loader


class _Loader:
    def __init__(self, text: str, path: str):
        self.text = text
        self.path = path
        self.constructor = SafeConstructor()

    # -- errors
    def fail(self, line: int | None, ypath: str | None, message: str, hint: str) -> WorldError:
        if ypath is not None:
            message = f"{ypath or 'top level'}: {message}"
        return WorldError(message, location=Location(self.path, line), hint=hint)

    def fail_at(self, y: _Y, message: str, hint: str) -> WorldError:
        return self.fail(y.line, y.path, message, hint)

    # -- YAML -> node tree
    def compose(self) -> yaml.Node | None:
        try:
            return yaml.compose(self.text, Loader=yaml.SafeLoader)
        except yaml.MarkedYAMLError as exc:
            mark = exc.problem_mark or exc.context_mark
            line = mark.line + 1 if mark is not None else None
            problem = exc.problem or exc.context or "malformed YAML"
            if exc.problem and exc.context and not exc.context.startswith("while"):
                problem = f"{exc.context}, {exc.problem}"
            hint = "check the indentation, colons and brackets near this line"
            if "\t" in problem or "'\\t'" in problem:
                hint = "YAML does not allow tabs for indentation; indent with spaces"
            elif "another document" in problem:
                hint = "a world file holds exactly one YAML document; remove the extra `---`"
            raise self.fail(line, None, f"invalid YAML: {problem}", hint) from None
        except yaml.YAMLError as exc:  # reader errors: control characters and the like
            pos = getattr(exc, "position", None)
            line = self.text[:pos].count("\n") + 1 if isinstance(pos, int) else None
            reason = getattr(exc, "reason", None) or "unreadable characters"
            raise self.fail(line, None, f"invalid YAML: {reason}",
                            "remove the control character from the file") from None

    def build(self, node: yaml.Node, path: str, active: set[int]) -> _Y:
        line = node.start_mark.line + 1
        if isinstance(node, yaml.ScalarNode):
            return _Y("scalar", self.scalar(node, path), line, path, raw=node.value)
        if id(node) in active:
            raise self.fail(line, path, "a recursive YAML alias",
                            "write the value out instead of referring to itself")
        active.add(id(node))
        try:
            if isinstance(node, yaml.SequenceNode):
                items = [self.build(c, f"{path}[{i}]", active) for i, c in enumerate(node.value)]
                return _Y("seq", items, line, path)
            assert isinstance(node, yaml.MappingNode)
            out: dict[str, _Y] = {}
            key_lines: dict[str, int] = {}
            for key_node, value_node in node.value:
                kline = key_node.start_mark.line + 1
                if not isinstance(key_node, yaml.ScalarNode):
                    raise self.fail(kline, path, "a mapping key must be a plain name",
                                    "keys are names such as `start` or `r1`")
                if key_node.tag == "tag:yaml.org,2002:merge":
                    raise self.fail(kline, path, "YAML merge keys (<<) are not supported",
                                    "write the keys out in full")
                key = self.scalar(key_node, path)
                if not isinstance(key, str):
                    raise self.fail(
                        kline, path,
                        f"the key {key_node.value!r} is read by YAML as "
                        f"{_describe(_Y('scalar', key, kline, path, key_node.value))}, "
                        "not as a name",
                        f"quote it: \"{key_node.value}\": ... (YAML reads yes/no/on/off/"
                        "true/false as booleans and digits as numbers)")
                if key in out:
                    raise self.fail(kline, path, f"duplicate key {key!r} (first on line "
                                    f"{key_lines[key]})",
                                    "YAML would silently keep only the last one; remove or "
                                    "rename one of them")
                key_lines[key] = kline
                out[key] = self.build(value_node, _child(path, key), active)
            return _Y("map", out, line, path, key_lines=key_lines)
        finally:
            active.discard(id(node))

    def scalar(self, node: yaml.ScalarNode, path: str) -> Any:
        try:
            return self.constructor.construct_object(node, deep=True)
        except (ConstructorError, ValueError, OverflowError) as exc:
            problem = getattr(exc, "problem", None) or str(exc)
            raise self.fail(node.start_mark.line + 1, path,
                            f"cannot read the value {node.value!r}: {problem}",
                            "use plain YAML values (names, numbers, lists, mappings); "
                            "tags such as !!python are not allowed") from None

    # -- typed access
    def expect(self, y: _Y, kind: str, what: str, hint: str) -> None:
        if y.kind != kind:
            raise self.fail_at(y, f"expected {what}, got {_describe(y)}", hint)

    def keys(self, y: _Y, required: Sequence[str], optional: Sequence[str], what: str,
             example: str, missing_hint: str | None = None) -> dict[str, _Y]:
        self.expect(y, "map", f"a mapping ({what})", f"write it as {example}")
        allowed = [*required, *optional]
        for key in y.value:
            if key not in allowed:
                raise self.fail(y.key_lines[key], _child(y.path, key), f"unknown key {key!r}",
                                f"{_did_you_mean(key, allowed)}allowed keys here: "
                                f"{', '.join(allowed)}")
        for key in required:
            if key not in y.value:
                raise self.fail_at(y, f"missing key {key!r}", missing_hint or (
                    f"{what} needs: {', '.join(required)}; e.g. {example}"))
        return y.value

    def integer(self, y: _Y, what: str, *, positive: bool = False) -> int:
        v = y.value
        if y.kind != "scalar" or isinstance(v, bool) or not isinstance(v, int):
            raise self.fail_at(y, f"expected {what} (an integer), got {_describe(y)}",
                               "write a whole number without quotes, e.g. 5")
        if positive and v <= 0:
            raise self.fail_at(y, f"{what} must be positive, got {v}",
                               "write a whole number of at least 1")
        return v

    def string(self, y: _Y, what: str, hint: str) -> str:
        if y.kind != "scalar" or not isinstance(y.value, str):
            raise self.fail_at(y, f"expected {what} (a string), got {_describe(y)}", hint)
        return y.value

    def name(self, key: str, parent: _Y, what: str) -> str:
        """Check an agent/request name: usable as an argument in a spec."""
        line = parent.key_lines[key]
        if len(key) > MAX_NAME:
            raise self.fail(line, _child(parent.path, _short(key)),
                            f"the {what} name is {len(key)} characters long",
                            f"names have at most {MAX_NAME} characters")
        path = _child(parent.path, key)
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
        node = self.compose()
        if node is None:
            raise self.fail(1, "", "the file is empty",
                            "a world file starts with `format: tltlc.world` and `version: 1` "
                            "(see docs/world.md)")
        root = self.build(node, "", set())
        self.expect(root, "map", "a mapping", "a world file is a mapping that starts with "
                    "`format: tltlc.world` and `version: 1`")
        top = root.value
        if "format" not in top:
            raise self.fail_at(root, "missing key 'format'",
                               "a world file starts with `format: tltlc.world`")
        fmt = top["format"]
        if fmt.kind != "scalar" or fmt.value != FORMAT:
            raise self.fail_at(fmt, f"expected {FORMAT!r}, got {_describe(fmt)}",
                               f"a world file starts with `format: {FORMAT}`")
        if "version" not in top:
            raise self.fail_at(root, "missing key 'version'", "add `version: 1`")
        ver = top["version"]
        version = self.integer(ver, "the format version")
        if version != VERSION:
            raise self.fail_at(ver, f"format version {version} is not supported",
                               f"this tltlc reads version {VERSION} world files")
        self.keys(root, _TOP_REQUIRED, _TOP_OPTIONAL, "a world file", "",
                  f"a world file needs: {', '.join(_TOP_REQUIRED)} (see docs/world.md)")

        name = Path(self.path).stem or "world"
        if "name" in top:
            name = self.string(top["name"], "the world's name", 'write e.g. name: "my-world"')
            if not name.strip():
                raise self.fail_at(top["name"], "the name is empty", "write a short name")
            if len(name) > MAX_WORLD_NAME:
                raise self.fail_at(top["name"], f"the name is {len(name)} characters long",
                                   f"a world's name has at most {MAX_WORLD_NAME} characters")
            bad = next((ch for ch in name if _unprintable(ch)), None)
            if bad is not None:
                raise self.fail_at(top["name"], f"the name contains the control character "
                                   f"U+{ord(bad):04X}", "write the name on one line, in "
                                   "printable characters")
        horizon = self.integer(top["horizon"], "the horizon", positive=True)
        actions = "neighbors"
        if "actions" in top:
            ay = top["actions"]
            if ay.kind != "scalar" or ay.value not in ACTIONS:
                raise self.fail_at(ay, f"expected one of {', '.join(ACTIONS)}, got "
                                   f"{_describe(ay)}",
                                   "neighbors: move to the k-th neighbour; vertices: the paper's "
                                   "A_i = V_i ∪ Σ_i ∪ {ε}")
            actions = ay.value
        consts = dict(DEFAULT_CONSTANTS)
        if "constants" in top:
            cy = top["constants"]
            for key, vy in self.keys(cy, (), tuple(DEFAULT_CONSTANTS), "constants",
                                     "{go: 0.5, do: 1.0}").items():
                consts[key] = self.positive_number(vy, key)

        graph = self.graph(top["graph"])
        requests = self.requests(top["requests"], graph)
        agents = self.agents(top["agents"], graph, requests)
        return self.finish(name, graph, requests, agents, horizon, actions, consts)

    def positive_number(self, y: _Y, key: str) -> float:
        v = y.value
        if y.kind != "scalar" or isinstance(v, bool) or not isinstance(v, int | float):
            raise self.fail_at(y, f"expected a positive number, got {_describe(y)}",
                               f"{key} is C{'1 = C3' if key == 'go' else '2'} of Eqs. 7-8, e.g. "
                               f"{DEFAULT_CONSTANTS[key]}")
        if not math.isfinite(v) or v <= 0:
            raise self.fail_at(y, f"expected a positive number, got {y.raw}",
                               f"the constants are finite and > 0 (default "
                               f"{key}: {DEFAULT_CONSTANTS[key]})")
        return float(v)

    # ------------------------------------------------------------------------- graph
    def graph(self, gy: _Y) -> _GraphInfo:
        g = self.keys(gy, (), ("grid", "walls", "blocked", "vertices", "edges"), "the graph",
                      "{grid: {rows: 5, cols: 5}} or {vertices: [a, b], edges: [[a, b]]}")
        if "grid" in g and "vertices" in g:
            raise self.fail(gy.key_lines["vertices"], _child(gy.path, "vertices"),
                            "a graph is either a grid or a list of vertices, not both",
                            "remove `grid` or `vertices` (with its `edges`)")
        if "grid" in g:
            if "edges" in g:
                raise self.fail(gy.key_lines["edges"], _child(gy.path, "edges"),
                                "edges only apply to general graphs",
                                "a grid has its 4-neighbour edges; remove edges with `walls`")
            return self.grid(g["grid"], g.get("walls"), g.get("blocked"))
        if "vertices" in g:
            for key, hint in (("walls", "leave the edge out of `edges`"),
                              ("blocked", "leave the vertex out of `vertices`")):
                if key in g:
                    raise self.fail(gy.key_lines[key], _child(gy.path, key),
                                    f"{key} only apply to grid graphs", hint)
            return self.general(g["vertices"], g.get("edges"))
        raise self.fail_at(gy, "missing key 'grid' or 'vertices'",
                           "write grid: {rows: 5, cols: 5}, or vertices: [...] and edges: [...]")

    def grid(self, y: _Y, walls: _Y | None, blocked: _Y | None) -> _GraphInfo:
        dims = self.keys(y, ("rows", "cols"), (), "a grid", "{rows: 5, cols: 5}")
        rows = self.integer(dims["rows"], "the number of rows", positive=True)
        cols = self.integer(dims["cols"], "the number of columns", positive=True)
        if rows * cols > MAX_VERTICES:
            raise self.fail_at(y, f"a {rows}x{cols} grid has more than {MAX_VERTICES} cells",
                               "use a smaller grid")
        info = _GraphInfo(labels=[str(v) for v in range(rows * cols)], grid=(rows, cols))
        info.lookup = {lab: i for i, lab in enumerate(info.labels)}
        n = rows * cols
        removed: set[frozenset[int]] = set()
        if walls is not None:
            self.expect(walls, "seq", "a list of walls", "write walls: [[7, 12], [8, 13]]")
            first: dict[frozenset[int], int] = {}
            for wy in walls.value:
                if wy.kind != "seq" or len(wy.value) != 2:
                    raise self.fail_at(wy, f"expected a pair of cells, got {_describe(wy)}"
                                       + (f" of {len(wy.value)}" if wy.kind == "seq" else ""),
                                       "a wall is written [a, b] with two neighbouring cells")
                a, b = (self.grid_vertex(c, info) for c in wy.value)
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
            self.expect(blocked, "seq", "a list of cells", "write blocked: [13, 14]")
            seen: dict[int, int] = {}
            for by in blocked.value:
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

    def general(self, vy: _Y, ey: _Y | None) -> _GraphInfo:
        self.expect(vy, "seq", "a list of vertex names", "write vertices: [a, b, c]")
        if not vy.value:
            raise self.fail_at(vy, "the graph has no vertices", "list at least one vertex")
        if len(vy.value) > MAX_VERTICES:
            raise self.fail_at(vy, f"more than {MAX_VERTICES} vertices", "use a smaller graph")
        labels: list[str] = []
        lookup: dict[str, int] = {}
        lines: list[int] = []
        for y in vy.value:
            v = y.value
            ok = y.kind == "scalar" and not isinstance(v, bool) and (
                (isinstance(v, int) and v >= 0) or (isinstance(v, str) and bool(_NAME.match(v))))
            if not ok:
                raise self.fail_at(y, f"expected a vertex name, got {_describe(y)}",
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
            self.expect(ey, "seq", "a list of edges", "write edges: [[a, b], [b, c]]")
            first: dict[frozenset[int], int] = {}
            for y in ey.value:
                if y.kind != "seq" or len(y.value) != 2:
                    raise self.fail_at(y, f"expected a pair of vertices, got {_describe(y)}"
                                       + (f" of {len(y.value)}" if y.kind == "seq" else ""),
                                       "an edge is written [a, b] (undirected)")
                a, b = (self.general_vertex(c, info) for c in y.value)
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

    def grid_vertex(self, y: _Y, info: _GraphInfo) -> int:
        rows, cols = info.grid  # type: ignore[misc]
        v = y.value
        if y.kind != "scalar" or isinstance(v, bool) or not isinstance(v, int):
            raise self.fail_at(y, f"expected a vertex number, got {_describe(y)}",
                               f"grid vertices are numbers 0..{rows * cols - 1} "
                               "(row * cols + col, row 0 on top)")
        if not 0 <= v < rows * cols:
            raise self.fail_at(y, f"vertex {v} is not in the {rows}x{cols} grid",
                               f"grid vertices are numbered 0..{rows * cols - 1} "
                               "(row * cols + col, row 0 on top)")
        return v

    def general_vertex(self, y: _Y, info: _GraphInfo) -> int:
        v = y.value
        if y.kind != "scalar" or isinstance(v, bool) or not isinstance(v, int | str):
            raise self.fail_at(y, f"expected a vertex name, got {_describe(y)}",
                               f"the vertices are: {_listing(info.labels)}")
        idx = info.lookup.get(str(v))
        if idx is None:
            raise self.fail_at(y, f"unknown vertex {str(v)!r}",
                               f"{_did_you_mean(str(v), info.labels)}the vertices are: "
                               f"{_listing(info.labels)}")
        return idx

    def vertex(self, y: _Y, info: _GraphInfo, what: str) -> int:
        """A vertex that must be present (not a blocked cell)."""
        v = self.grid_vertex(y, info) if info.grid else self.general_vertex(y, info)
        if not info.present[v]:
            raise self.fail_at(y, f"vertex {v} is blocked", f"{what} cannot be on a blocked "
                               "cell; move it or unblock the cell")
        return v

    def vertex_list(self, y: _Y, info: _GraphInfo, what: str, example: str) -> list[int]:
        self.expect(y, "seq", "a list of vertices", f"write {example}")
        if not y.value:
            raise self.fail_at(y, "the list is empty", f"list at least one vertex, e.g. {example}")
        out: list[int] = []
        seen: dict[int, int] = {}
        for item in y.value:
            v = self.vertex(item, info, what)
            if v in seen:
                raise self.fail_at(item, f"duplicate vertex {info.labels[v]} (first on line "
                                   f"{seen[v]})", "list each vertex once")
            seen[v] = item.line
            out.append(v)
        return out

    # ---------------------------------------------------------------------- requests
    def requests(self, ry: _Y, info: _GraphInfo) -> list[_RequestInfo]:
        self.expect(ry, "map", "a mapping of request names", "write requests: {s1: {at: [21]}}")
        out: list[_RequestInfo] = []
        for key, y in ry.value.items():
            name = self.name(key, ry, "request")
            if key in info.lookup and info.grid is None:
                raise self.fail(ry.key_lines[key], _child(ry.path, key),
                                f"the name {key!r} is already a vertex (line "
                                f"{info.vertex_lines[key]})",
                                "a spec could not tell them apart in dist(r, x); rename one")
            body = self.keys(y, ("at",), (), f"request {name}", "{at: [21]}")
            at = self.vertex_list(body["at"], info, "a request", "at: [21]")
            out.append(_RequestInfo(name, at, ry.key_lines[key], body["at"]))
        return out

    # ------------------------------------------------------------------------ agents
    def agents(self, ay: _Y, info: _GraphInfo, requests: list[_RequestInfo]) -> list[_AgentInfo]:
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
            path = _child(ay.path, key)
            if key in req_index:
                raise self.fail(line, path, f"the name {key!r} is already a request (line "
                                f"{req_line[key]})", "agents and requests need distinct names")
            if key in info.lookup and info.grid is None:
                raise self.fail(line, path, f"the name {key!r} is already a vertex (line "
                                f"{info.vertex_lines[key]})",
                                "agents and vertices need distinct names")
            body = self.keys(y, ("start", "services"), ("reach",), f"agent {name}",
                             "{start: 4, services: [s1, s3]}")
            start = self.vertex(body["start"], info, "an agent's start")
            sy = body["services"]
            self.expect(sy, "seq", "a list of request names", "write services: [s1, s3]")
            services: list[int] = []
            seen: dict[str, int] = {}
            for item in sy.value:
                if item.kind != "scalar" or not isinstance(item.value, str):
                    raise self.fail_at(item, f"expected a request name, got {_describe(item)}",
                                       f"the requests are: {_listing(req_index)}")
                if item.value not in req_index:
                    raise self.fail_at(item, f"unknown request {item.value!r}",
                                       f"{_did_you_mean(item.value, list(req_index))}the "
                                       f"requests are: {_listing(req_index)}")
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
            out.append(_AgentInfo(name, start, services, reach, line))
        return out

    # ---------------------------------------------------------------- cross checks
    def finish(self, name: str, info: _GraphInfo, requests: list[_RequestInfo],
               agents: list[_AgentInfo], horizon: int, actions: str,
               consts: dict[str, float]) -> World:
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
            names = ", ".join(agents[i].name for i in owners[r])
            if not any(spots):
                starts = ", ".join(f"{agents[i].name} from {info.labels[agents[i].start]}"
                                   for i in owners[r])
                who = (f"its owner {names} cannot" if len(owners[r]) == 1
                       else f"none of its owners ({names}) can")
                raise self.fail(req.at_y.line, f"requests.{req.name}.at",
                                f"{who} reach it: no path to {where} ({starts})",
                                "check walls, blocked cells and the owners' reach lists, or "
                                "move the request")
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
            requests=tuple(Request(q.name, tuple(q.at), tuple(owners[r]))
                           for r, q in enumerate(requests)),
            agents=tuple(Agent(a.name, a.start, tuple(a.services), tuple(a.reach))
                         for a in agents),
            horizon=horizon,
            actions=actions,
            go=consts["go"],
            do=consts["do"],
            path=self.path,
        )

    @staticmethod
    def reachable(agent: _AgentInfo, info: _GraphInfo) -> set[int]:
        """Vertices the agent can reach from its start inside its reach (BFS)."""
        allowed = set(agent.reach)
        seen = {agent.start}
        queue = deque([agent.start])
        while queue:
            v = queue.popleft()
            for w in info.neighbors[v]:
                if w is not None and w in allowed and w not in seen:
                    seen.add(w)
                    queue.append(w)
        return seen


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
    at_y: _Y


@dataclass
class _AgentInfo:
    name: str
    start: int
    services: list[int]
    reach: list[int]
    line: int
