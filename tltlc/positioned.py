"""Positioned YAML: the one way tltlc reads a YAML input file (world, train.yaml, weights).

A file is *composed* with PyYAML's safe loader into a node tree; the whole document is never
constructed (no ``yaml.load``, no ``yaml.safe_load``). Each scalar is constructed on its own
by the safe constructor, so every value becomes a :class:`Node` that remembers its line and
its YAML path (``agents.r2.start``, ``edges[3].weight``). That is what lets every message say
``file:line: error: yaml.path: message`` and carry a hint. Composing ourselves also lets us
refuse what ``yaml.safe_load`` would silently accept or resolve:

- a duplicate mapping key (``safe_load`` keeps the last one);
- a key that YAML reads as something other than a name (``no:`` is the boolean false);
- merge keys (``<<``), a recursive alias, a tag such as ``!!python/name``, a second document.

Every problem goes through the reader's :data:`ErrorFactory`, which turns a :class:`Problem`
into that reader's :class:`~tltlc.errors.TltlcError` subclass (``WorldError``,
``ConfigError``, ``ArtifactError``), so each reader keeps its error class and exit code 2.
The checks of the values themselves are declared with :mod:`tltlc.schema`.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from yaml.constructor import ConstructorError, SafeConstructor

from .errors import Location, TltlcError
from .limits import (
    MAX_DEPTH,
    MAX_INPUT_BYTES,
    YAML_ALIAS_BUDGET,
    Refused,
    clip,
    read_limited,
    size_text,
)

_NUMBER_TAGS = ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float")


class _TooDeep(Exception):
    def __init__(self, line: int):
        super().__init__(line)
        self.line = line


class _BoundedLoader(yaml.SafeLoader):
    """The safe loader, composing at most :data:`~tltlc.limits.MAX_DEPTH` levels (PyYAML's
    composer recurses, so a deeper file would end in ``RecursionError``)."""

    def __init__(self, stream: str):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise _TooDeep(self.peek_event().start_mark.line + 1)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


@dataclass(frozen=True)
class Problem:
    """One mistake in a YAML file, before it becomes the reader's exception."""

    message: str
    path: str  # the file, as shown
    line: int | None
    ypath: str | None  # the YAML path of the value ("" the document; None: the file itself)
    hint: str
    key_path: str | None = None  # when it is about a mapping key: that key's YAML path

    def headline(self) -> str:
        """``yaml.path: message`` (``top level: ...`` for the document itself)."""
        if self.ypath is None:
            return self.message
        return f"{self.ypath or 'top level'}: {self.message}"

    def location(self) -> Location:
        return Location(self.path, self.line)


ErrorFactory = Callable[[Problem], TltlcError]


def raising(cls: type[TltlcError]) -> ErrorFactory:
    """The usual factory: ``cls("yaml.path: message", location=file:line, hint=...)``."""

    def make(p: Problem) -> TltlcError:
        return cls(p.headline(), location=p.location(), hint=p.hint)

    return make


# --------------------------------------------------------------------- the node tree


@dataclass
class Node:
    """A YAML value with its position: a mapping, a list or a scalar."""

    kind: str  # "map", "seq" or "scalar"
    value: Any  # dict[str, Node] | list[Node] | a scalar
    line: int  # 1-based line where the value starts
    path: str  # YAML path: "agents.r1.reach[2]" ("" for the document)
    raw: str | None = None  # a scalar's text as written
    key_lines: dict[str, int] = field(default_factory=dict)  # mappings: key -> its line

    @property
    def is_null(self) -> bool:
        return self.kind == "scalar" and self.value is None


def child(path: str, key: str) -> str:
    """The YAML path of ``key`` inside the mapping at ``path``."""
    return f"{path}.{key}" if path else key


def describe(y: Node) -> str:
    """What a value is, as a message says it: ``the boolean yes``, ``a list``."""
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


def listing(items: Iterable[str], limit: int = 12) -> str:
    items = list(items)
    if not items:
        return "(none)"
    if len(items) > limit:
        return ", ".join(items[:limit]) + f", ... ({len(items)} in all)"
    return ", ".join(items)


def did_you_mean(word: str, choices: Sequence[str]) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1)
    return f"did you mean {close[0]!r}? " if close else ""


# -------------------------------------------------------------------------- reading


class Document:
    """One YAML file being read: its text, where it came from and how its errors look.

    ``noun`` names the kind of file in messages (``world file``); ``docs`` is the page that
    describes it (``docs/world.md``)."""

    def __init__(self, text: str, path: str, error: ErrorFactory, *, noun: str, docs: str):
        self.text = text
        self.path = path
        self.error = error
        self.noun = noun
        self.docs = docs
        self.constructor = SafeConstructor()
        self.seen: set[int] = set()   # the YAML nodes built so far (aliases rebuild them)
        self.rebuilt = 0              # values built a second time or more, through aliases

    @classmethod
    def from_file(cls, path: str | Path, error: ErrorFactory, *, noun: str,
                  docs: str) -> Document:
        """Read ``path`` as UTF-8; an unreadable file is a located error too."""
        p = str(path)
        try:
            data = read_limited(path)
        except (OSError, ValueError, Refused) as exc:
            reason = ("no such file" if isinstance(exc, FileNotFoundError)
                      else exc.reason if isinstance(exc, Refused)
                      else "a NUL byte in the path" if isinstance(exc, ValueError)
                      else exc.strerror or str(exc))
            raise error(Problem(f"cannot read the {noun} ({reason})", p, None, None,
                                f"check the path; a {noun} is YAML (see {docs})")) from None
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as exc:
            line = data[: exc.start].count(b"\n") + 1
            raise error(Problem(f"the {noun} is not valid UTF-8", p, line, None,
                                "save the file as UTF-8")) from None
        return cls(text, p, error, noun=noun, docs=docs)

    # -- errors
    def fail(self, line: int | None, ypath: str | None, message: str, hint: str, *,
             key_path: str | None = None) -> TltlcError:
        return self.error(Problem(message, self.path, line, ypath, hint, key_path))

    def fail_at(self, y: Node, message: str, hint: str) -> TltlcError:
        return self.fail(y.line, y.path, message, hint)

    def expect(self, y: Node, kind: str, what: str, hint: str) -> None:
        """``y`` is a ``map``, a ``seq`` or a ``scalar``, else ``expected {what}, got ...``."""
        if y.kind != kind:
            raise self.fail_at(y, f"expected {what}, got {describe(y)}", hint)

    # -- YAML -> node tree
    def root(self) -> Node | None:
        """The document as a node tree; ``None`` for an empty file (comments only)."""
        node = self.compose()
        return None if node is None else self.build(node, "", set())

    def compose(self) -> yaml.Node | None:
        if len(self.text) > MAX_INPUT_BYTES:
            raise self.fail(None, None, f"the {self.noun} is larger than the limit of "
                            f"{size_text(MAX_INPUT_BYTES)}", "split or shorten the file")
        loader: _BoundedLoader | None = None
        try:
            loader = _BoundedLoader(self.text)  # checks the characters already
            return loader.get_single_node()
        except _TooDeep as exc:
            raise self.fail(exc.line, None, f"lists and mappings nest more than {MAX_DEPTH} "
                            "levels deep", "flatten the file") from None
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
                hint = f"a {self.noun} holds exactly one YAML document; remove the extra `---`"
            raise self.fail(line, None, f"invalid YAML: {problem}", hint) from None
        except yaml.YAMLError as exc:  # reader errors: control characters and the like
            pos = getattr(exc, "position", None)
            line = self.text[:pos].count("\n") + 1 if isinstance(pos, int) else None
            reason = getattr(exc, "reason", None) or "unreadable characters"
            raise self.fail(line, None, f"invalid YAML: {reason}",
                            "remove the control character from the file") from None
        finally:
            if loader is not None:
                loader.dispose()

    def build(self, node: yaml.Node, path: str, active: set[int]) -> Node:
        line = node.start_mark.line + 1
        if id(node) in self.seen:   # reached again through an alias: counts against a budget
            self.rebuilt += 1
            if self.rebuilt > YAML_ALIAS_BUDGET:
                raise self.fail(line, path, f"YAML aliases expand to more than "
                                f"{YAML_ALIAS_BUDGET} values",
                                "write the values out instead of repeating aliases (a file "
                                "of nested aliases can expand to billions of values)")
        else:
            self.seen.add(id(node))
        if isinstance(node, yaml.ScalarNode):
            return Node("scalar", self.scalar(node, path), line, path, raw=node.value)
        if id(node) in active:
            raise self.fail(line, path, "a recursive YAML alias",
                            "write the value out instead of referring to itself")
        active.add(id(node))
        try:
            if isinstance(node, yaml.SequenceNode):
                items = [self.build(c, f"{path}[{i}]", active) for i, c in enumerate(node.value)]
                return Node("seq", items, line, path)
            assert isinstance(node, yaml.MappingNode)
            out: dict[str, Node] = {}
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
                        f"{describe(Node('scalar', key, kline, path, key_node.value))}, "
                        "not as a name",
                        f"quote it: \"{key_node.value}\": ... (YAML reads yes/no/on/off/"
                        "true/false as booleans and digits as numbers)")
                if key in out:
                    raise self.fail(kline, path, f"duplicate key {key!r} (first on line "
                                    f"{key_lines[key]})",
                                    "the key is given twice, and YAML would silently keep only "
                                    "the last one; remove or rename one of them",
                                    key_path=child(path, key))
                key_lines[key] = kline
                out[key] = self.build(value_node, child(path, key), active)
            return Node("map", out, line, path, key_lines=key_lines)
        finally:
            active.discard(id(node))

    def scalar(self, node: yaml.ScalarNode, path: str) -> Any:
        if node.tag in _NUMBER_TAGS and ":" in node.value and node.style is None:
            raise self.fail(node.start_mark.line + 1, path,
                            f"{clip(node.value)!r} is a YAML 1.1 sexagesimal (base 60) number",
                            f"YAML 1.1 reads {clip(node.value)} as a number in base 60 (1:0 is "
                            "60); write the number in decimal, or quote it if it is a name")
        try:
            return self.constructor.construct_object(node, deep=True)
        except (ConstructorError, ValueError, OverflowError) as exc:
            problem = getattr(exc, "problem", None) or str(exc)
            raise self.fail(node.start_mark.line + 1, path,
                            f"cannot read the value {clip(node.value)!r}: {clip(problem)}",
                            "use plain YAML values (names, numbers, lists, mappings); "
                            "tags such as !!python are not allowed") from None
