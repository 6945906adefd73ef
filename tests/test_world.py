"""World files: loading, the graph model, shortest paths, and every malformed-file error.

Each file in ``tests/assets/worlds/`` that does not start with ``ok_`` holds one mistake.
``CASES`` below gives, written down by hand from the files (never taken from tltlc's
output): the line the error must point at, the YAML path the message must start with, a
regular expression for the rest of the message, and a piece of text that must appear on
that line of the file (a check on the table itself).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml

from tltlc.errors import TltlcError, WorldError
from tltlc.world import load as load_mod
from tltlc.world.graph import distances, go_distance, request_distance, shared_table
from tltlc.world.load import load_world, load_world_text
from tltlc.world.model import GRID_DIRECTIONS

ROOT = Path(__file__).resolve().parents[1]
WORLDS = Path(__file__).resolve().parent / "assets" / "worlds"
PAPER = ROOT / "specs" / "paper" / "world.yaml"
SCHEMA = ROOT / "tltlc" / "schemas" / "world.schema.json"


def manhattan(rows: int, cols: int) -> np.ndarray:
    r, c = np.divmod(np.arange(rows * cols), cols)
    return (np.abs(r[:, None] - r[None, :]) + np.abs(c[:, None] - c[None, :])).astype(float)


# ------------------------------------------------------------------ the paper world


def test_paper_world_model() -> None:
    w = load_world(PAPER)
    assert w.name == "paper-example" and w.path == str(PAPER)
    assert w.graph.grid == (5, 5) and w.graph.num_vertices == 25
    assert w.graph.labels == tuple(str(v) for v in range(25))
    assert all(w.graph.present)
    assert [r.name for r in w.requests] == ["s1", "s2", "s3"]
    assert [r.at for r in w.requests] == [(21,), (5,), (12,)]
    assert [r.owners for r in w.requests] == [(0,), (1,), (0, 1)]
    assert [r.shared for r in w.requests] == [False, False, True]
    r1, r2 = w.agents
    assert (r1.name, r1.start, r1.services) == ("r1", 4, (0, 2))
    assert (r2.name, r2.start, r2.services) == ("r2", 18, (1, 2))
    assert r1.reach == r2.reach == tuple(range(25))
    assert (w.horizon, w.actions, w.go, w.do) == (50, "neighbors", 0.5, 1.0)
    assert w.agent_index("r2") == 1 and w.request_index("s3") == 2


def test_grid_neighbours_in_N_E_S_W_order() -> None:
    g = load_world(PAPER).graph
    assert GRID_DIRECTIONS == ("N", "E", "S", "W")
    assert g.max_degree == 4 and all(len(n) == 4 for n in g.neighbors)
    assert g.neighbors[0] == (None, 1, 5, None)  # top-left corner
    assert g.neighbors[4] == (None, None, 9, 3)  # top-right corner
    assert g.neighbors[12] == (7, 13, 17, 11)  # centre
    assert g.neighbors[24] == (19, None, None, 23)  # bottom-right corner
    assert g.neighbors[21] == (16, 22, None, 20)


def test_walls_and_blocked_cells() -> None:
    w = load_world(WORLDS / "ok_walls.yaml")
    g = w.graph
    assert g.neighbors[7] == (2, 8, None, 6)  # the wall removed 7 -> 12 (south)
    assert g.neighbors[12] == (None, None, 17, 11)  # wall to the north, 13 blocked to the east
    assert g.neighbors[13] == (None, None, None, None)  # a blocked cell has no neighbours
    assert g.neighbors[14] == (9, None, 19, None)  # its west neighbour 13 is blocked
    assert g.present[13] is False and sum(g.present) == 24
    assert g.index(13) is None and g.index("12") == 12
    assert 13 not in w.agents[0].reach and len(w.agents[0].reach) == 24
    # same requests and agents as the paper world: only the graph differs
    p = load_world(PAPER)
    assert (w.requests, w.horizon, w.go, w.do) == (p.requests, p.horizon, p.go, p.do)
    assert [(a.name, a.start, a.services) for a in w.agents] == \
        [(a.name, a.start, a.services) for a in p.agents]


def test_general_graph() -> None:
    w = load_world(WORLDS / "ok_general.yaml")
    g = w.graph
    assert g.grid is None and g.labels == ("hall", "kitchen", "lab", "dock", "store")
    # k-th neighbour in the order of `vertices`, padded with None to the max degree (3: lab)
    assert g.neighbors == ((1, 3, None), (0, 2, None), (1, 3, 4), (0, 2, None),
                           (2, None, None))
    assert g.index("lab") == 2 and g.index("attic") is None
    assert [r.at for r in w.requests] == [(4,), (1, 3), (2, 0)]
    assert [r.owners for r in w.requests] == [(0,), (1,), (0, 1)]
    assert w.agents[1].reach == (4, 2, 3, 0)  # the reach list as given
    assert w.agents[0].reach == (0, 1, 2, 3, 4)
    assert (w.actions, w.go, w.do, w.horizon) == ("vertices", 0.25, 2.0, 20)


def test_numbered_general_graph_and_defaults() -> None:
    w = load_world(WORLDS / "ok_numbered.yaml")
    assert w.graph.labels == ("10", "20", "30", "40")
    assert w.graph.neighbors == ((1, None), (0, 2), (1, None), (None, None))
    assert w.name == "ok_numbered"  # default: the file name
    assert (w.actions, w.go, w.do) == ("neighbors", 0.5, 1.0)
    assert w.agents[1].services == ()
    assert w.graph.index(30) == 2


def test_load_world_text_and_path() -> None:
    w = load_world_text(PAPER.read_text(), "some/where.yaml")
    assert w.path == "some/where.yaml"
    assert w == load_world_text(PAPER.read_text(), "some/where.yaml")


def test_keywords_match_the_parser() -> None:
    from tltlc.logic.parse import KEYWORDS

    assert load_mod.KEYWORDS == KEYWORDS


def test_safe_load_would_hide_the_duplicate() -> None:
    """The reason for composing ourselves: safe_load keeps the last r1 silently."""
    text = (WORLDS / "duplicate_agent.yaml").read_text()
    assert list(yaml.safe_load(text)["agents"]) == ["r1"]
    with pytest.raises(WorldError):
        load_world_text(text)


# -------------------------------------------------------------------------- schema


def test_schema_accepts_the_valid_worlds() -> None:
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads(SCHEMA.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    for path in [PAPER, *sorted(WORLDS.glob("ok_*.yaml"))]:
        jsonschema.validate(yaml.safe_load(path.read_text()), schema)


@pytest.mark.parametrize("stem", ["unknown_top_key", "unknown_agent_key", "wrong_format",
                                  "wrong_version", "version_bool", "horizon_bool",
                                  "horizon_zero", "grid_negative", "bad_actions",
                                  "bad_constant", "unknown_constant", "services_not_list",
                                  "missing_horizon", "missing_start", "keyword_agent_name",
                                  "request_at_string", "duplicate_service"])
def test_schema_rejects_structural_mistakes(stem: str) -> None:
    # (not grid_float: JSON Schema counts 5.0 as an integer; tltlc does not)
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads(SCHEMA.read_text())
    data = yaml.safe_load((WORLDS / f"{stem}.yaml").read_text())
    assert not jsonschema.Draft202012Validator(schema).is_valid(data)


# ----------------------------------------------------------------------- distances


def test_paper_distances_by_hand() -> None:
    w = load_world(PAPER)
    d = distances(w)
    assert d.shape == (2, 25, 25) and d.dtype == np.float64
    # r1 at 4 = (0, 4) to s1 at 21 = (4, 1): |0 - 4| + |4 - 1| = 7
    assert d[0, 4, 21] == 7
    # r2 at 18 = (3, 3) to s2 at 5 = (1, 0): 2 + 3 = 5; to s3 at 12 = (2, 2): 1 + 1 = 2
    assert d[1, 18, 5] == 5 and d[1, 18, 12] == 2
    np.testing.assert_array_equal(d[0], manhattan(5, 5))
    np.testing.assert_array_equal(d[1], manhattan(5, 5))


def test_distances_are_cached_and_read_only() -> None:
    w = load_world(PAPER)
    d = distances(w)
    assert distances(w) is d
    with pytest.raises(ValueError):
        d[0, 0, 0] = 1.0


def test_walls_and_blocked_cells_change_distances() -> None:
    d = distances(load_world(WORLDS / "ok_walls.yaml"))[0]
    # 7 and 12 are neighbours but walled off: 7 -> 6 -> 11 -> 12 (7 -> 8 -> 13 is blocked)
    assert d[7, 12] == 3 and d[12, 7] == 3
    # 12 -> 14 would pass the blocked 13: around it, 12 -> 17 -> 18 -> 19 -> 14
    assert d[12, 14] == 4
    assert np.isinf(d[13]).all() and np.isinf(d[:, 13]).all()
    # r1's start 4 to s3 at 12: no longer 4 (through 7), but 4 -> 3 -> 2 -> 1 -> 6 -> 11 -> 12
    # or 4 -> 9 -> 14 -> 19 -> 18 -> 17 -> 12: 6 steps
    assert d[4, 12] == 6
    # untouched: 4 -> 21 still 7
    assert d[4, 21] == 7
    assert np.allclose(d, d.T, equal_nan=False)


def test_general_graph_distances() -> None:
    w = load_world(WORLDS / "ok_general.yaml")
    d = distances(w)
    inf = np.inf
    # r1 may use every vertex: hall kitchen lab dock store
    np.testing.assert_array_equal(d[0], [
        [0, 1, 2, 1, 3],
        [1, 0, 1, 2, 2],
        [2, 1, 0, 1, 1],
        [1, 2, 1, 0, 2],
        [3, 2, 1, 2, 0],
    ])
    # r2's reach leaves out the kitchen: hall is 2 from lab (via dock), kitchen unreachable
    np.testing.assert_array_equal(d[1], [
        [0, inf, 2, 1, 3],
        [inf, inf, inf, inf, inf],
        [2, inf, 0, 1, 1],
        [1, inf, 1, 0, 2],
        [3, inf, 1, 2, 0],
    ])


def test_isolated_vertex_is_unreachable() -> None:
    d = distances(load_world(WORLDS / "ok_numbered.yaml"))[0]
    assert d[0, 2] == 2 and d[3, 3] == 0 and np.isinf(d[0, 3]) and np.isinf(d[3, 0])


def test_request_distance_and_eq8_tables() -> None:
    w = load_world(WORLDS / "ok_general.yaml")
    d = distances(w)
    rd = request_distance(w, d)
    assert rd.shape == (2, 5, 3)
    # clean at kitchen or dock: from lab, r1 is 1 from both; r2 (no kitchen) 1 from dock
    assert rd[0, 2, 1] == 1 and rd[1, 2, 1] == 1
    # from hall: r1 1 (kitchen or dock); r2 1 (dock)
    assert rd[0, 0, 1] == 1 and rd[1, 0, 1] == 1
    # fetch at store from hall: 3 for both
    assert rd[0, 0, 0] == 3 and rd[1, 0, 0] == 3
    np.testing.assert_array_equal(rd, request_distance(w))
    t = shared_table(w, 2, d)  # lift at lab, hall; owners r1, r2
    assert t.shape == (2, 5, 2)
    np.testing.assert_array_equal(t[1, 4], [d[1, 4, 2], d[1, 4, 0]])
    # Eq. 8: r1 at kitchen, r2 at store: lab -> max(1, 1) = 1, hall -> max(1, 3) = 3 -> 1
    # Eq. 7: fetch (r1 only) from kitchen: 2; clean (r2 only) from store: dock 2
    g = go_distance(w, np.array([[1, 4], [0, 0], [2, 2]]))
    np.testing.assert_array_equal(g, [[2, 2, 1], [3, 1, 0], [1, 1, 0]])


def test_reach_restricts_distances() -> None:
    text = """format: tltlc.world
version: 1
graph: {grid: {rows: 3, cols: 3}}
requests: {s1: {at: [2]}}
agents:
  r1: {start: 0, services: [s1], reach: [0, 3, 6, 7, 8, 5, 2]}
  r2: {start: 0, services: [s1]}
horizon: 9
"""
    d = distances(load_world_text(text))
    assert d[0, 0, 2] == 6 and d[1, 0, 2] == 2  # r1 must go around the U
    assert np.isinf(d[0, 4]).all() and np.isinf(d[0, :, 1]).all()


def test_large_grid_matches_manhattan() -> None:
    text = """format: tltlc.world
version: 1
graph: {grid: {rows: 30, cols: 40}}
requests: {s1: {at: [1199]}}
agents: {r1: {start: 0, services: [s1]}}
horizon: 9
"""
    d = distances(load_world_text(text))[0]
    np.testing.assert_array_equal(d, manhattan(30, 40))


def test_random_graphs_match_a_plain_bfs() -> None:
    from collections import deque

    rng = np.random.default_rng(7)
    for trial in range(5):
        n = int(rng.integers(5, 40))
        names = [f"v{i}" for i in range(n)]
        edges = {tuple(sorted(map(int, rng.choice(n, 2, replace=False))))
                 for _ in range(int(rng.integers(0, 2 * n)))}
        reach = sorted(set(map(int, rng.choice(n, int(rng.integers(1, n + 1)), replace=False))))
        start = reach[0]
        text = (f"format: tltlc.world\nversion: 1\ngraph:\n  vertices: [{', '.join(names)}]\n"
                f"  edges: [{', '.join(f'[v{a}, v{b}]' for a, b in sorted(edges))}]\n"
                f"requests: {{s1: {{at: [v{start}]}}}}\n"
                f"agents: {{r1: {{start: v{start}, services: [s1], "
                f"reach: [{', '.join(f'v{v}' for v in reach)}]}}}}\nhorizon: 3\n")
        d = distances(load_world_text(text, f"random{trial}"))[0]
        adj: dict[int, set[int]] = {v: set() for v in range(n)}
        for a, b in edges:
            if a in reach and b in reach:
                adj[a].add(b)
                adj[b].add(a)
        want = np.full((n, n), np.inf)
        for s in reach:
            want[s, s] = 0
            q = deque([s])
            while q:
                u = q.popleft()
                for x in adj[u]:
                    if np.isinf(want[s, x]):
                        want[s, x] = want[s, u] + 1
                        q.append(x)
        np.testing.assert_array_equal(d, want)


# ---------------------------------------------------------------- malformed worlds


@dataclass(frozen=True)
class Case:
    line: int
    path: str | None  # the YAML path the message starts with (None: a YAML syntax error)
    message: str  # regular expression searched in the message after the path
    text: str  # text that appears on `line` of the file (checks this table)


CASES: dict[str, Case] = {
    # YAML itself
    "yaml_syntax": Case(4, None, r"invalid YAML: mapping values are not allowed",
                        "name: paper: example"),
    "yaml_tab": Case(5, None, r"invalid YAML: .*'\\t'", "\tgrid:"),
    "yaml_unclosed_flow": Case(9, None, r"invalid YAML: expected ',' or '\]'", "s2: {at: [5}"),
    "two_documents": Case(15, None, r"invalid YAML: expected a single document", "---"),
    "recursive_alias": Case(4, "graph.grid", r"recursive YAML alias", "graph: &g"),
    "duplicate_agent": Case(13, "agents", r"duplicate key 'r1' \(first on line 12\)",
                            "r1: {start: 18"),
    "duplicate_top_key": Case(15, "top level", r"duplicate key 'name' \(first on line 4\)",
                              "name: again"),
    "bool_agent_name": Case(13, "agents", r"the key 'no' is read by YAML as the boolean",
                            "no: {start: 18"),
    # the document
    "empty": Case(1, "top level", r"the file is empty", "# malformed"),
    "not_mapping": Case(2, "top level", r"expected a mapping, got a list", "- format:"),
    "wrong_format": Case(2, "format", r"expected 'tltlc.world', got the string 'tltlc.fspa'",
                         "format: tltlc.fspa"),
    "wrong_version": Case(3, "version", r"format version 2 is not supported", "version: 2"),
    "version_bool": Case(3, "version", r"an integer\), got the boolean true", "version: true"),
    "unknown_top_key": Case(14, "horizn", r"unknown key 'horizn'", "horizn: 50"),
    "missing_horizon": Case(2, "top level", r"missing key 'horizon'", "format: tltlc.world"),
    "horizon_bool": Case(14, "horizon", r"an integer\), got the boolean yes", "horizon: yes"),
    "horizon_zero": Case(14, "horizon", r"must be positive, got 0", "horizon: 0"),
    "bad_actions": Case(15, "actions", r"expected one of neighbors, vertices, got the string "
                        r"'moves'", "actions: moves"),
    "bad_constant": Case(15, "constants.go", r"expected a positive number, got -0.5",
                         "go: -0.5"),
    "unknown_constant": Case(17, "constants.done", r"unknown key 'done'", "done: 1.0"),
    # the graph
    "grid_negative": Case(6, "graph.grid.rows", r"must be positive, got -5", "rows: -5"),
    "grid_float": Case(6, "graph.grid.cols", r"an integer\), got the number 5.0", "cols: 5.0"),
    "wall_not_adjacent": Case(7, "graph.walls[1]", r"cells 7 and 13 are not neighbours",
                              "[7, 13]"),
    "grid_and_vertices": Case(6, "graph.vertices", r"either a grid or a list of vertices",
                              "vertices: [a, b]"),
    "general_walls": Case(7, "graph.walls", r"walls only apply to grid graphs", "walls:"),
    "general_duplicate_vertex": Case(8, "graph.vertices[2]", r"duplicate vertex 'hall' "
                                     r"\(first on line 6\)", "- hall"),
    "general_self_loop": Case(6, "graph.edges[1]", r"an edge from 'kitchen' to itself",
                              "[kitchen, kitchen]"),
    "general_unknown_vertex": Case(12, "requests.fetch.at[1]", r"unknown vertex 'labb'",
                                   "at: [kitchen, labb]"),
    "general_vertex_request_clash": Case(8, "requests.kitchen", r"already a vertex \(line 5\)",
                                         "kitchen: {at: [kitchen]}"),
    # requests
    "blocked_request": Case(11, "requests.s3.at[0]", r"vertex 12 is blocked", "s3: {at: [12]}"),
    "request_at_string": Case(9, "requests.s2.at[0]", r"expected a vertex number, got the "
                              r"string '5'", 's2: {at: ["5"]}'),
    "unserved_request": Case(11, "requests.s4", r"no agent serves this request",
                             "s4: {at: [0]}"),
    "unreachable_request": Case(12, "requests.s1.at", r"its owner r1 cannot reach it",
                                "s1: {at: [21]}"),
    "reach_disconnected": Case(9, "requests.s1.at", r"its owner r1 cannot reach it",
                               "at: [3]"),
    "shared_no_common_vertex": Case(10, "requests.s3.at", r"no vertex that all its owners "
                                    r"\(r1, r2\) can reach", "s3: {at: [0, 4]}"),
    # agents
    "start_outside_grid": Case(13, "agents.r2.start", r"vertex 31 is not in the 5x5 grid",
                               "start: 31"),
    "blocked_start": Case(13, "agents.r1.start", r"vertex 4 is blocked", "r1: {start: 4"),
    "start_not_in_reach": Case(12, "agents.r1.start", r"the start 4 is not in r1's reach",
                               "reach: [21, 16, 11, 12]"),
    "missing_start": Case(10, "agents.r1", r"missing key 'start'", "services: [s1]"),
    "unknown_agent_key": Case(12, "agents.r1.speed", r"unknown key 'speed'", "speed: 2"),
    "agent_request_same_name": Case(13, "agents.s2", r"the name 's2' is already a request "
                                    r"\(line 9\)", "s2: {start: 18"),
    "keyword_agent_name": Case(13, "agents.F", r"'F' is a TLTL keyword", "F: {start: 18"),
    "unknown_service": Case(13, "agents.r2.services[1]", r"unknown request 's4'",
                            "services: [s2, s4]"),
    "duplicate_service": Case(13, "agents.r2.services[2]", r"request 's2' is listed twice",
                              "services: [s2, s3, s2]"),
    "services_not_list": Case(13, "agents.r2.services", r"expected a list of request names, "
                              r"got the string 's2'", "services: s2"),
}


def test_every_malformed_world_is_in_the_table() -> None:
    files = {p.stem for p in WORLDS.glob("*.yaml") if not p.stem.startswith("ok_")}
    assert files == set(CASES)
    assert len(CASES) >= 20


@pytest.mark.parametrize("stem", sorted(CASES))
def test_malformed_world(stem: str) -> None:
    case = CASES[stem]
    path = WORLDS / f"{stem}.yaml"
    lines = path.read_text(encoding="utf-8").split("\n")
    assert case.text in lines[case.line - 1], "the table's line is wrong"
    with pytest.raises(WorldError) as info:
        load_world(path)
    exc = info.value
    assert isinstance(exc, TltlcError) and exc.exit_code == 2
    assert exc.location is not None
    assert (exc.location.path, exc.location.line) == (str(path), case.line)
    # no chained exception would be printed with it
    assert exc.__cause__ is None and (exc.__context__ is None or exc.__suppress_context__)
    text = exc.render()
    assert "Traceback" not in text
    first, *rest = text.split("\n")
    head = f"{path}:{case.line}: error: "
    assert first.startswith(head), first
    message = first[len(head):]
    if case.path is not None:
        assert message.startswith(case.path + ": "), message
        message = message[len(case.path) + 2:]
    assert re.search(case.message, message), message
    assert len(rest) == 1 and rest[0].startswith("hint: ") and len(rest[0]) > 10
    assert str(exc) == text


def test_the_brief_example_line() -> None:
    """The headline reads `file:line: error: yaml.path: message`."""
    text = (WORLDS / "start_outside_grid.yaml").read_text()
    with pytest.raises(WorldError) as info:
        load_world_text(text, "world.yaml")
    assert info.value.render().split("\n")[0] == \
        "world.yaml:13: error: agents.r2.start: vertex 31 is not in the 5x5 grid"


def test_unreadable_files(tmp_path: Path) -> None:
    with pytest.raises(WorldError) as info:
        load_world(tmp_path / "missing.yaml")
    assert "cannot read the world file" in info.value.message and info.value.hint
    bad = tmp_path / "latin1.yaml"
    bad.write_bytes(b"format: tltlc.world\nname: caf\xe9\n")
    with pytest.raises(WorldError) as info:
        load_world(bad)
    assert info.value.location is not None and info.value.location.line == 2
    assert "UTF-8" in info.value.message


@pytest.mark.parametrize(("snippet", "path", "message"), [
    ("horizon: 50.0", "horizon", "an integer"),
    ("horizon: '50'", "horizon", "the string '50'"),
    ("horizon: ~", "horizon", "nothing"),
    ("horizon: [50]", "horizon", "a list"),
    ("name: ''", "name", "empty"),
    ("name: 7", "name", "the integer 7"),
    ("constants: {go: .inf}", "constants.go", "positive number"),
    ("constants: {do: true}", "constants.do", "the boolean true"),
    ("constants: {go: 1, go: 2}", "constants", "duplicate key 'go'"),
    ("constants: [0.5]", "constants", "a list"),
    ("actions: true", "actions", "the boolean true"),
])
def test_more_type_errors(snippet: str, path: str, message: str) -> None:
    key = snippet.split(":")[0]
    text = PAPER.read_text()
    line = next(ln for ln in text.split("\n") if ln.startswith(key + ":"))
    text = text.replace(line, snippet)
    with pytest.raises(WorldError) as info:
        load_world_text(text, "w.yaml")
    assert info.value.message.startswith(path + ": ") and message in info.value.message


@pytest.mark.parametrize(("old", "new", "message"), [
    ("s1: {at: [21]}", "s1: {at: []}", "the list is empty"),
    ("s1: {at: [21]}", "s1: {at: [21, 21]}", "duplicate vertex 21"),
    ("s1: {at: [21]}", "s1: {at: 21}", "expected a list of vertices"),
    ("s1: {at: [21]}", "s1-x: {at: [21]}", "not a valid request name"),
    ("services: [s1, s3]}", "services: [s1, s3], reach: [4, 31]}", "reach[1]: vertex 31"),
    ("services: [s1, s3]}", "services: [s1, s3], reach: []}", "the list is empty"),
    ("grid: {rows: 5, cols: 5}", "grid: {rows: 5}", "missing key 'cols'"),
    ("grid: {rows: 5, cols: 5}", "grid: {rows: 5, cols: 5}\n  walls: [[7]]", "a pair of cells"),
    ("grid: {rows: 5, cols: 5}", "grid: {rows: 5, cols: 5}\n  walls: [[7, 12], [12, 7]]",
     "duplicate wall"),
    ("grid: {rows: 5, cols: 5}", "grid: {rows: 5, cols: 5}\n  blocked: [3, 3]", "twice"),
    ("grid: {rows: 5, cols: 5}", "grid: {rows: 5, cols: 5}\n  edges: [[1, 2]]",
     "edges only apply to general graphs"),
    ("grid: {rows: 5, cols: 5}", "vertices: []", "no vertices"),
    ("grid: {rows: 5, cols: 5}", "{}", "missing key 'grid' or 'vertices'"),
    ("agents:\n  r1: {start: 4, services: [s1, s3]}\n  r2: {start: 18, services: [s2, s3]}",
     "agents: {}", "there are no agents"),
    ("name: paper-example", "name: paper-example\n<<: {horizon: 3}", "merge keys"),
    ("horizon: 50", "horizon: !!python/name:os.system 50", "cannot read"),
])
def test_more_errors(old: str, new: str, message: str) -> None:
    text = PAPER.read_text()
    assert old in text
    with pytest.raises(WorldError) as info:
        load_world_text(text.replace(old, new), "w.yaml")
    assert message in info.value.message, info.value.message
    assert info.value.hint


def test_agent_name_clashes_with_vertex() -> None:
    text = (WORLDS / "ok_general.yaml").read_text().replace("r2:", "dock:")
    with pytest.raises(WorldError, match="already a vertex"):
        load_world_text(text)


def test_blocked_vertex_in_reach() -> None:
    text = (WORLDS / "ok_walls.yaml").read_text().replace(
        "services: [s1, s3]}", "services: [s1, s3], reach: [4, 13]}")
    with pytest.raises(WorldError) as info:
        load_world_text(text, "w.yaml")
    assert info.value.message == "agents.r1.reach[1]: vertex 13 is blocked"
    assert info.value.location is not None and info.value.location.line == 15


def test_mutated_worlds_fail_cleanly() -> None:
    """Random edits of valid worlds either load or raise a WorldError, never anything else."""
    rng = np.random.default_rng(11)
    sources = [PAPER.read_text(), *(p.read_text() for p in sorted(WORLDS.glob("ok_*.yaml")))]
    alphabet = list("[]{}:,-#'\"&*!|>\t\n 0123456789abrsx.~") + ["true", "null", "  ", "---"]
    outcomes = {"ok": 0, "error": 0}
    for trial in range(400):
        text = sources[trial % len(sources)]
        for _ in range(int(rng.integers(1, 4))):
            i = int(rng.integers(0, len(text)))
            op = rng.integers(0, 3)
            if op == 0:
                text = text[:i] + text[i + 1:]
            elif op == 1:
                text = text[:i] + str(rng.choice(alphabet)) + text[i:]
            else:
                lines = text.split("\n")
                j, k = rng.integers(0, len(lines), size=2)
                lines[j], lines[k] = lines[k], lines[j]
                text = "\n".join(lines)
        try:
            load_world_text(text, f"mutant{trial}.yaml")
            outcomes["ok"] += 1
        except WorldError as exc:
            assert exc.location is not None and exc.location.path == f"mutant{trial}.yaml"
            assert exc.hint and "Traceback" not in exc.render()
            outcomes["error"] += 1
    assert outcomes["error"] > 100
