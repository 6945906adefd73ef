"""The LALR parser for ``grammar.lark``, loaded from tables shipped inside the package.

Building the parser from the grammar costs about 40 ms, a noticeable part of a CLI call.
Lark's own ``cache=True`` avoids that with a *pickle* under a predictable name in the
shared temp folder, which anyone who writes that file first can use to run code as the
user (see docs/security.md). tltlc never unpickles anything. Instead, the parser's tables
are serialized once, as plain JSON, into ``parser_tables.json`` next to the grammar
(regenerate with ``python -m tltlc.logic.parser_tables``; a test checks the file is current).

Loading JSON cannot execute code, and the file lives in the installed package, writable
only by whoever installed it. The file records the grammar's sha256 and the Lark version
that wrote it; if either differs from what is installed, the parser is built from the
grammar instead (slower, never wrong).
"""

from __future__ import annotations

import hashlib
import json
import sys
from importlib import resources
from pathlib import Path
from typing import Any

import lark
from lark import Lark
from lark.grammar import Rule
from lark.lexer import TerminalDef

FORMAT = "tltlc-parser-tables"
TABLES_FILE = "parser_tables.json"

# the options the parser is built with (the only ones; the tables depend on them)
OPTIONS: dict[str, Any] = {
    "parser": "lalr",
    "start": ["start", "formula_only"],
    "lexer": "basic",  # keywords are keywords everywhere, never names
    "propagate_positions": True,
    "maybe_placeholders": False,
}


def grammar_text() -> str:
    return resources.files(__package__).joinpath("grammar.lark").read_text(encoding="utf-8")


def grammar_sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


# Lark's serialized form uses tuples and dicts with integer keys, which JSON does not
# have; both are tagged on the way out and restored on the way in.
def _encode(obj: Any) -> Any:
    if isinstance(obj, dict):
        if all(isinstance(k, str) for k in obj) and not {"__tuple__", "__items__"} & set(obj):
            return {k: _encode(v) for k, v in obj.items()}
        return {"__items__": [[_encode(k), _encode(v)] for k, v in obj.items()]}
    if isinstance(obj, tuple):
        return {"__tuple__": [_encode(v) for v in obj]}
    if isinstance(obj, list):
        return [_encode(v) for v in obj]
    if obj is None or isinstance(obj, (str, int, float, bool)):
        return obj
    raise TypeError(f"cannot serialize {type(obj).__name__} in the parser tables")


def _decode(obj: dict) -> Any:
    if "__tuple__" in obj and len(obj) == 1:
        return tuple(obj["__tuple__"])
    if "__items__" in obj and len(obj) == 1:
        return {k: v for k, v in obj["__items__"]}  # tuple keys were decoded already
    return obj


def build() -> Lark:
    """The parser, built from the grammar (no cache of any kind)."""
    return Lark(grammar_text(), **OPTIONS)


def tables_json(parser: Lark, grammar: str) -> str:
    """The serialized tables of ``parser`` as canonical JSON text."""
    data, memo = parser.memo_serialize([TerminalDef, Rule])
    doc = {
        "format": FORMAT,
        "grammar_sha256": grammar_sha256(grammar),
        "lark": lark.__version__,
        "data": _encode(data),
        "memo": _encode(memo),
    }
    return json.dumps(doc, sort_keys=True, separators=(",", ":")) + "\n"


def load_shipped() -> Lark | None:
    """The parser from the shipped tables, or None when they do not fit this install."""
    try:
        raw = resources.files(__package__).joinpath(TABLES_FILE).read_text(encoding="utf-8")
        doc = json.loads(raw, object_hook=_decode)
    except (OSError, ValueError):
        return None
    if (
        not isinstance(doc, dict)
        or doc.get("format") != FORMAT
        or doc.get("lark") != lark.__version__
        or doc.get("grammar_sha256") != grammar_sha256(grammar_text())
    ):
        return None
    try:
        return Lark.load({"data": doc["data"], "memo": doc["memo"]})
    except Exception:  # tables from a damaged file: build from the grammar instead
        return None


def parser() -> Lark:
    """The shipped tables when they fit, else a parser built from the grammar."""
    return load_shipped() or build()


def write_tables(path: Path | None = None) -> Path:
    """Regenerate ``parser_tables.json`` (run after editing the grammar or upgrading Lark)."""
    target = path or Path(__file__).with_name(TABLES_FILE)
    grammar = grammar_text()
    target.write_text(tables_json(build(), grammar), encoding="utf-8")
    return target


if __name__ == "__main__":
    sys.stdout.write(f"wrote {write_tables()}\n")
