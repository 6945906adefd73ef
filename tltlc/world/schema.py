"""The declared schema of a world file: the one table that :mod:`tltlc.world.load` checks
against and that ``tltlc/schemas/world.schema.json`` is generated from.

Regenerate the JSON Schema after editing the table::

    python -m tltlc.world.schema          # writes tltlc/schemas/world.schema.json
    python -m tltlc.world.schema --check  # exit 1 if the file is stale

The loader takes from this table every mapping's keys (required and optional), the type,
bounds and hint of every scalar (``format``, ``version``, ``name``, ``horizon``, ``actions``,
the constants, a grid's ``rows`` and ``cols``), the defaults, and the rule for names
(pattern, keywords, length). The checks that depend on the graph (vertices inside the grid,
walls between neighbours, known vertices and services, no duplicates, every request served
and reachable) are the loader's own code; the table declares the shape of those lists and
mappings for the JSON Schema only.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from ..schema import (
    Const,
    Enum,
    Field,
    Integer,
    ListOf,
    MapOf,
    Number,
    OneOf,
    Probability,
    Record,
    Ref,
    Schema,
    String,
)

FORMAT = "tltlc.world"
VERSION = 1
# the keywords of the TLTL grammar (tltlc.logic.parse.KEYWORDS): names that a spec could
# not use as a predicate argument
KEYWORD_LIST = tuple("spec true false not and or implies iff xor next wnext eventually always "
                     "until then release wuntil X WX F G U T R W".split())
KEYWORDS = frozenset(KEYWORD_LIST)
NAME_PATTERN = "[A-Za-z_][A-Za-z0-9_]*"
MAX_NAME = 64  # agent, request and vertex names (they appear in predicates and pictures)
MAX_WORLD_NAME = 200  # a title; file names made from it are shorter still (tltlc.filenames)
MAX_HORIZON = 100_000  # steps of an episode: a batch keeps every step of its episodes in memory

NAME = String(pattern=NAME_PATTERN, not_in=KEYWORD_LIST, max_length=MAX_NAME)
VERTEX = OneOf((Integer(minimum=0), Ref("name")))
VERTEX_LIST = ListOf(Ref("vertex"), min_items=1, unique=True)
PAIR = ListOf(Ref("vertex"), min_items=2, max_items=2)

GRID = Record({
    "rows": Field(Integer(minimum=1), required=True, what="the number of rows"),
    "cols": Field(Integer(minimum=1), required=True, what="the number of columns"),
})
GRID_GRAPH = Record({
    "grid": Field(GRID, required=True),
    "walls": Field(ListOf(ListOf(Integer(minimum=0), min_items=2, max_items=2))),
    "blocked": Field(ListOf(Integer(minimum=0), unique=True)),
})
GENERAL_GRAPH = Record({
    "vertices": Field(Ref("vertexList"), required=True),
    "edges": Field(ListOf(Ref("pair"))),
})
SERVE = ("all", "any")
REQUEST = Record({
    "at": Field(Ref("vertexList"), required=True, description="l(s)"),
    "serve": Field(Enum(SERVE), default="all",
                   description="with several owners: `all` (every owner together, on one "
                               "vertex of l(s), in one step) or `any` (any one owner alone)",
                   hint="serve: all -- every owner serves together, at one vertex of `at`, "
                        "in the same step; serve: any -- any one of the owners serves alone"),
})
AGENT = Record({
    "start": Field(Ref("vertex"), required=True),
    "services": Field(ListOf(Ref("name"), unique=True), required=True, description="Σ_i"),
    "reach": Field(Ref("vertexList"), description="V_i (default: every vertex)"),
    "slip": Field(Probability(), description="this agent's slip probability (default: the "
                                             "world's dynamics.slip)"),
    "fail": Field(Probability(), description="this agent's service failure probability "
                                             "(default: the world's dynamics.fail)"),
})
DYNAMICS = Record({
    "slip": Field(Probability(), default=0.0,
                  description="each move fails with this probability: the agent stays",
                  hint="slip: the probability that a move fails and the agent stays where it "
                       "is, in [0, 1) (default 0)"),
    "fail": Field(Probability(), default=0.0,
                  description="each service action does nothing with this probability",
                  hint="fail: the probability that a service action does nothing, in [0, 1) "
                       "(default 0)"),
})
CONSTANTS = Record({
    "go": Field(Number(exclusive_minimum=0), default=0.5, description="C1 = C3 of Eqs. 7-8",
                hint="go is C1 = C3 of Eqs. 7-8: a finite number > 0 (default 0.5)"),
    "do": Field(Number(exclusive_minimum=0), default=1.0, description="C2 of Eq. 7",
                hint="do is C2 of Eq. 7: a finite number > 0 (default 1.0)"),
})
ACTIONS = ("neighbors", "vertices")
WORLD = Record({
    "format": Field(Const(FORMAT), required=True,
                    hint=f"a world file starts with `format: {FORMAT}`"),
    "version": Field(Integer(const=VERSION), required=True, what="the format version",
                     hint=f"this tltlc reads version {VERSION} world files: write "
                          f"`version: {VERSION}`"),
    "name": Field(String(min_length=1, max_length=MAX_WORLD_NAME), what="the world's name",
                  hint=f'write a short name on one line (at most {MAX_WORLD_NAME} '
                       'characters), e.g. name: "my-world"',
                  description="default: the file name without its extension"),
    "graph": Field(OneOf((Ref("gridGraph"), Ref("generalGraph"))), required=True),
    "requests": Field(MapOf(Ref("request"), keys=Ref("name")), required=True),
    "agents": Field(MapOf(Ref("agent"), keys=Ref("name"), min_items=1), required=True),
    "horizon": Field(Integer(minimum=1, maximum=MAX_HORIZON), required=True,
                     what="the horizon",
                     hint=f"the horizon is the most steps of an episode: a whole number "
                          f"from 1 to {MAX_HORIZON} (the learners keep every step of a "
                          "batch of episodes in memory)"),
    "actions": Field(Enum(ACTIONS), default="neighbors",
                     hint="neighbors: move to the k-th neighbour; vertices: the paper's "
                          "A_i = V_i ∪ Σ_i ∪ {ε}"),
    "constants": Field(CONSTANTS),
    "dynamics": Field(DYNAMICS, description="slips and failed services (absent: a "
                                            "deterministic world); agents may override both"),
    "zones": Field(MapOf(Ref("vertexList"), keys=Ref("name")),
                   description="named sets of vertices (e.g. hazard: [14, 21]), read by "
                               "in(agent, zone) and in(any, zone) in specs"),
})
DEFAULT_CONSTANTS: dict[str, float] = CONSTANTS.defaults

SCHEMA = Schema(
    WORLD,
    id=f"{FORMAT}/{VERSION}",
    title=f"tltlc world file (YAML), version {VERSION}",
    description=(
        "The structure of a world file (docs/world.md), generated from tltlc/world/schema.py "
        "by `python -m tltlc.world.schema`: do not edit. tltlc checks more than this schema "
        "can say: vertices inside the grid, walls between neighbours, no blocked start or "
        "request vertex, known services, every request served and reachable, distinct "
        "names; and integers are written without a fraction (JSON Schema accepts 5.0 as an "
        "integer, tltlc does not)."),
    defs={
        "name": NAME,
        "vertex": VERTEX,
        "vertexList": VERTEX_LIST,
        "pair": PAIR,
        "gridGraph": GRID_GRAPH,
        "generalGraph": GENERAL_GRAPH,
        "request": REQUEST,
        "agent": AGENT,
    },
)

PATH = Path(__file__).resolve().parent.parent / "schemas" / "world.schema.json"


def json_schema(schema: Schema = SCHEMA) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of world files, generated from the table above."""
    return schema.json()


def json_schema_text(schema: Schema = SCHEMA) -> str:
    """:func:`json_schema` as the text of ``tltlc/schemas/world.schema.json``."""
    return json.dumps(json_schema(schema), indent=2, ensure_ascii=False) + "\n"


def main(argv: list[str]) -> int:
    text = json_schema_text()
    if argv == ["--check"]:
        current = PATH.read_text(encoding="utf-8") if PATH.exists() else ""
        if current != text:
            sys.stderr.write(f"{PATH} is stale: run `python -m tltlc.world.schema`\n")
            return 1
        return 0
    if argv:
        sys.stderr.write("usage: python -m tltlc.world.schema [--check]\n")
        return 2
    PATH.write_text(text, encoding="utf-8")
    sys.stdout.write(f"wrote {PATH}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
