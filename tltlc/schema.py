"""Declarative schemas: one table per input format, checked with line-precise messages and
exported as JSON Schema.

A schema is a tree of a few frozen types:

- scalars: :class:`Integer`, :class:`Number`, :class:`Probability`, :class:`Boolean`,
  :class:`String`, :class:`Enum`, :class:`Const` and :class:`Nullable` (a scalar or ``null``);
- structure: :class:`Record` (a mapping with fixed keys, each a :class:`Field`),
  :class:`MapOf` (a mapping with free keys), :class:`ListOf`, :class:`OneOf` and
  :class:`Ref` (a named definition of a :class:`Schema`).

A scalar checks a positioned YAML node (:meth:`Scalar.check`: the error is located at the
node's line and starts with its YAML path) or a plain Python value (:meth:`Scalar.conform`,
for flags and for objects built in Python); both return the value, converted where the type
says so (an ``int`` given for a ``float`` becomes a ``float``). A :class:`Record` checks the
keys of a mapping node (:meth:`Record.keys`: unknown keys with a "did you mean", missing ones).
Every type has a ``json()``: :meth:`Schema.json` is the JSON Schema (draft 2020-12) of a file
format, generated from the same table the reader checks against.

:func:`of_hint` maps a real type hint (``int``, ``float``, ``bool``, ``str``, ``X | None``,
``Literal[...]``) to a scalar type, and :func:`record_of` builds the :class:`Record` of a
dataclass from :func:`typing.get_type_hints`, so that a configuration dataclass is its own
schema.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

from .positioned import Document, Node, child, describe, did_you_mean


class _Missing:
    """No default (``dataclasses.MISSING`` cannot be a field's default)."""

    def __repr__(self) -> str:
        return "MISSING"


MISSING: Any = _Missing()


class Mismatch(Exception):
    """A value that does not fit its type; ``message`` is the whole sentence."""

    def __init__(self, message: str, hint: str):
        super().__init__(message)
        self.message = message
        self.hint = hint


class Type:
    """A schema type; :meth:`json` is its JSON Schema."""

    def json(self) -> dict[str, Any]:
        raise NotImplementedError


# -------------------------------------------------------------------------- scalars


class Scalar(Type):
    """A single YAML value. Subclasses say what they accept (:meth:`accepts`), how they say
    so (:meth:`expected`), which accepted values are still out of range (:meth:`bound`) and
    how a value is converted (:meth:`convert`)."""

    hint: ClassVar[str] = "see the documentation of this file format"

    def expected(self) -> str:
        raise NotImplementedError

    def default_hint(self) -> str:
        return self.hint

    def accepts(self, value: Any) -> bool:
        raise NotImplementedError

    def bound(self, value: Any, shown: str, subject: str) -> Mismatch | None:
        return None

    def convert(self, value: Any) -> Any:
        return value

    def conform(self, value: Any, *, what: str | None = None, hint: str | None = None,
                shown: str | None = None) -> Any:
        """``value`` checked and converted, else :class:`Mismatch`. ``what`` names the value
        in messages (``the horizon``); ``shown`` is how the message shows it (default: its
        ``repr``)."""
        shown = repr(value) if shown is None else shown
        label = f"{what} ({self.expected()})" if what else self.expected()
        if not self.accepts(value):
            raise Mismatch(f"expected {label}, got {shown}", hint or self.default_hint())
        problem = self.bound(value, shown, what or "the value")
        if problem is not None:
            raise Mismatch(problem.message, hint or problem.hint)
        return self.convert(value)

    def check(self, doc: Document, y: Node, *, what: str | None = None,
              hint: str | None = None) -> Any:
        """The value of the node ``y``; a mismatch is an error at its line and path."""
        try:
            if y.kind != "scalar":
                label = f"{what} ({self.expected()})" if what else self.expected()
                raise Mismatch(f"expected {label}, got {describe(y)}",
                               hint or self.default_hint())
            return self.conform(y.value, what=what, hint=hint, shown=describe(y))
        except Mismatch as m:
            raise doc.fail_at(y, m.message, m.hint) from None


def _raw(shown: str) -> str:
    """``-0.5`` from ``the number -0.5``: a range message shows the value as written."""
    for prefix in ("the integer ", "the number "):
        if shown.startswith(prefix):
            return shown[len(prefix):]
    return shown


@dataclass(frozen=True)
class Integer(Scalar):
    """A whole number (never a boolean, never ``5.0``); ``minimum`` and ``const`` bound it."""

    minimum: int | None = None
    const: int | None = None
    maximum: int | None = None
    hint: ClassVar[str] = "write a whole number without quotes, e.g. 5"

    def expected(self) -> str:
        return "an integer"

    def accepts(self, value: Any) -> bool:
        return isinstance(value, int) and not isinstance(value, bool)

    def bound(self, value: Any, shown: str, subject: str) -> Mismatch | None:
        if self.const is not None and value != self.const:
            return Mismatch(f"{subject} {value} is not supported", f"write {self.const}")
        if self.minimum is not None and value < self.minimum:
            if self.minimum == 1:
                return Mismatch(f"{subject} must be positive, got {value}",
                                "write a whole number of at least 1")
            return Mismatch(f"{subject} must be at least {self.minimum}, got {value}",
                            f"write a whole number of at least {self.minimum}")
        if self.maximum is not None and value > self.maximum:
            return Mismatch(f"{subject} must be at most {self.maximum}, got {value}",
                            f"write a whole number of at most {self.maximum}")
        return None

    def json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"type": "integer"}
        if self.minimum is not None:
            out["minimum"] = self.minimum
        if self.maximum is not None:
            out["maximum"] = self.maximum
        if self.const is not None:
            out["const"] = self.const
        return out


@dataclass(frozen=True)
class Number(Scalar):
    """A finite number (an integer or a float, never a boolean), converted to ``float``;
    ``exclusive_minimum=0`` makes it positive."""

    exclusive_minimum: float | None = None
    hint: ClassVar[str] = "write a number without quotes, e.g. 0.5"

    def expected(self) -> str:
        return "a positive number" if self.exclusive_minimum == 0 else "a number"

    def accepts(self, value: Any) -> bool:
        return isinstance(value, int | float) and not isinstance(value, bool)

    def bound(self, value: Any, shown: str, subject: str) -> Mismatch | None:
        low = self.exclusive_minimum
        try:
            finite = math.isfinite(value)
        except OverflowError:  # an integer of hundreds of digits: no float holds it
            finite = False
        if not finite or (low is not None and not value > low):
            what = "a positive number" if low == 0 else (
                "a finite number" if low is None else f"a finite number > {low}")
            return Mismatch(f"expected {what}, got {_raw(shown)}",
                            f"write {what}, e.g. 0.5")
        return None

    def convert(self, value: Any) -> Any:
        return float(value)

    def json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"type": "number"}
        if self.exclusive_minimum is not None:
            out["exclusiveMinimum"] = self.exclusive_minimum
        return out


@dataclass(frozen=True)
class Probability(Scalar):
    """A probability in [0, 1) (a finite number, never a boolean), converted to ``float``:
    the chance that something fails, which cannot be certain."""

    hint: ClassVar[str] = "write a number from 0 up to (not including) 1, e.g. 0.1"

    def expected(self) -> str:
        return "a probability in [0, 1)"

    def accepts(self, value: Any) -> bool:
        return isinstance(value, int | float) and not isinstance(value, bool)

    def bound(self, value: Any, shown: str, subject: str) -> Mismatch | None:
        try:
            ok = math.isfinite(value) and 0 <= value < 1
        except OverflowError:
            ok = False
        if not ok:
            return Mismatch(f"expected a probability in [0, 1), got {_raw(shown)}",
                            "write a number from 0 up to (not including) 1, e.g. 0.1: "
                            "a failure that always happens would make the task impossible")
        return None

    def convert(self, value: Any) -> Any:
        return float(value)

    def json(self) -> dict[str, Any]:
        return {"type": "number", "minimum": 0, "exclusiveMaximum": 1}


@dataclass(frozen=True)
class Boolean(Scalar):
    """``true`` or ``false`` (never 0 or 1)."""

    hint: ClassVar[str] = "write true or false"

    def expected(self) -> str:
        return "a boolean (true or false)"

    def accepts(self, value: Any) -> bool:
        return isinstance(value, bool)

    def json(self) -> dict[str, Any]:
        return {"type": "boolean"}


@dataclass(frozen=True)
class String(Scalar):
    """A string. ``min_length=1`` makes it non-empty. ``pattern`` (a regular expression that
    must match the whole string) and ``not_in`` (reserved words) are declared for the JSON
    Schema; readers that need specific messages for them check them themselves."""

    min_length: int = 0
    max_length: int | None = None
    pattern: str | None = None
    not_in: tuple[str, ...] = ()
    hint: ClassVar[str] = "write a string, e.g. a name"

    def expected(self) -> str:
        return "a non-empty string" if self.min_length == 1 else "a string"

    def accepts(self, value: Any) -> bool:
        return isinstance(value, str) and len(value) >= self.min_length

    def bound(self, value: Any, shown: str, subject: str) -> Mismatch | None:
        if self.max_length is not None and len(value) > self.max_length:
            return Mismatch(f"{subject} is {len(value)} characters long",
                            f"{subject} has at most {self.max_length} characters")
        return None

    def json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"type": "string"}
        if self.min_length:
            out["minLength"] = self.min_length
        if self.max_length is not None:
            out["maxLength"] = self.max_length
        if self.pattern is not None:
            out["pattern"] = f"^{self.pattern}$"
        if self.not_in:
            out["not"] = {"enum": list(self.not_in)}
        return out


@dataclass(frozen=True)
class Enum(Scalar):
    """One of a few strings."""

    values: tuple[str, ...]

    def expected(self) -> str:
        return "one of " + ", ".join(self.values)

    def accepts(self, value: Any) -> bool:
        return isinstance(value, str) and value in self.values

    def json(self) -> dict[str, Any]:
        return {"enum": list(self.values)}


@dataclass(frozen=True)
class Const(Scalar):
    """Exactly one value (a format tag)."""

    value: Any

    def expected(self) -> str:
        return repr(self.value)

    def accepts(self, value: Any) -> bool:
        return type(value) is type(self.value) and value == self.value

    def json(self) -> dict[str, Any]:
        return {"const": self.value}


@dataclass(frozen=True)
class Nullable(Scalar):
    """``inner`` or nothing (``null``, Python's ``None``)."""

    inner: Scalar

    def expected(self) -> str:
        return f"{self.inner.expected()} or nothing (null)"

    def default_hint(self) -> str:
        return self.inner.default_hint()

    def accepts(self, value: Any) -> bool:
        return value is None or self.inner.accepts(value)

    def bound(self, value: Any, shown: str, subject: str) -> Mismatch | None:
        return None if value is None else self.inner.bound(value, shown, subject)

    def convert(self, value: Any) -> Any:
        return None if value is None else self.inner.convert(value)

    def json(self) -> dict[str, Any]:
        return {"oneOf": [self.inner.json(), {"type": "null"}]}


# ------------------------------------------------------------------------ structure


@dataclass(frozen=True)
class Ref(Type):
    """The definition ``name`` of the enclosing :class:`Schema` (``#/$defs/name``)."""

    name: str

    def json(self) -> dict[str, Any]:
        return {"$ref": f"#/$defs/{self.name}"}


@dataclass(frozen=True)
class ListOf(Type):
    """A list of ``items``, of ``min_items`` to ``max_items`` of them; ``unique``: no item
    twice (checked by the reader, which knows when two items are the same: a vertex
    written by id and by label)."""

    items: Type
    min_items: int = 0
    max_items: int | None = None
    unique: bool = False

    def nodes(self, doc: Document, y: Node, what: str, hint: str,
              empty: tuple[str, str] | None = None) -> list[Node]:
        """The item nodes of ``y``, a sequence of an allowed length, else an error at its
        line: ``expected {what}, got ...`` (a list of a fixed length says the length it
        has); a list shorter than ``min_items`` says ``empty`` (message, hint) if given."""
        n = len(y.value) if y.kind == "seq" else None
        if self.max_items is not None and self.min_items == self.max_items \
                and n != self.min_items:
            raise doc.fail_at(y, f"expected {what}, got {describe(y)}"
                              + (f" of {n}" if n is not None else ""), hint)
        doc.expect(y, "seq", what, hint)
        assert n is not None
        if n < self.min_items:
            message, why = empty or (f"expected at least {self.min_items} items, got {n}",
                                     hint)
            raise doc.fail_at(y, message, why)
        if self.max_items is not None and n > self.max_items:
            raise doc.fail_at(y, f"expected at most {self.max_items} items, got {n}", hint)
        return list(y.value)

    def json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"type": "array"}
        if self.min_items:
            out["minItems"] = self.min_items
        if self.max_items is not None:
            out["maxItems"] = self.max_items
        if self.unique:
            out["uniqueItems"] = True
        out["items"] = self.items.json()
        return out


@dataclass(frozen=True)
class MapOf(Type):
    """A mapping whose keys are names the file chooses (``keys``) and whose values all have
    one type."""

    values: Type
    keys: Type | None = None
    min_items: int = 0

    def json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"type": "object"}
        if self.min_items:
            out["minProperties"] = self.min_items
        if self.keys is not None:
            out["propertyNames"] = self.keys.json()
        out["additionalProperties"] = self.values.json()
        return out


@dataclass(frozen=True)
class OneOf(Type):
    options: tuple[Type, ...]

    def json(self) -> dict[str, Any]:
        return {"oneOf": [t.json() for t in self.options]}


@dataclass(frozen=True)
class Array(Type):
    """An array, a member of an npz artifact (docs/formats.md): its dtype ``kinds``
    (numpy's kind letters: ``f`` float, ``iu`` integers, ``U`` text) and its ``shape``, one
    letter per axis: a size that the file's run names (``sizes``: ``S`` seeds, ``n``
    agents, ...), ``e`` at most the size ``E``, ``*`` any size; ``""`` is a scalar."""

    kinds: str
    shape: str = ""

    def fits(self, shape: tuple[int, ...], sizes: Mapping[str, int]) -> bool:
        """Whether an array of ``shape`` has this shape with these sizes."""
        if len(shape) != len(self.shape):
            return False
        for got, w in zip(shape, self.shape, strict=True):
            if w == "e":
                if got > sizes["E"]:
                    return False
            elif w != "*" and got != sizes[w]:
                return False
        return True

    def shape_text(self, sizes: Mapping[str, int]) -> str:
        """The shape with these sizes, as messages show it: ``(3, <= 100, any)``."""
        dims = [f"<= {sizes['E']}" if w == "e" else "any" if w == "*" else str(sizes[w])
                for w in self.shape]
        return "(" + ", ".join(dims) + ("," if len(dims) == 1 else "") + ")"

    def most_items(self, sizes: Mapping[str, int], any_size: int) -> int:
        """The most items an array of this shape holds (``*``: ``any_size``)."""
        n = 1
        for w in self.shape:
            n *= sizes["E"] if w == "e" else any_size if w == "*" else sizes.get(w, 1)
        return max(n, 1)

    def json(self) -> dict[str, Any]:
        return {"type": "array", "dtype_kinds": self.kinds, "shape": self.shape}


@dataclass(frozen=True)
class Field:
    """One key of a :class:`Record`: its type, whether it is required, its default, how
    messages name it (``what``), the hint for a wrong value, and its JSON description."""

    type: Type
    required: bool = False
    default: Any = MISSING
    what: str | None = None
    hint: str | None = None
    description: str | None = None

    def check(self, doc: Document, y: Node) -> Any:
        """The value of a scalar field, checked at the node's line and path."""
        assert isinstance(self.type, Scalar), "only scalar fields are checked as one value"
        return self.type.check(doc, y, what=self.what, hint=self.hint)

    def conform(self, value: Any) -> Any:
        assert isinstance(self.type, Scalar), "only scalar fields are checked as one value"
        return self.type.conform(value, what=self.what, hint=self.hint)

    def json(self) -> dict[str, Any]:
        out = self.type.json()
        if self.default is not MISSING:
            out["default"] = self.default
        if self.description is not None:
            out["description"] = self.description
        return out


@dataclass(frozen=True)
class Record(Type):
    """A mapping with fixed keys, in the order the file format documents them."""

    fields: Mapping[str, Field]

    @property
    def required(self) -> tuple[str, ...]:
        return tuple(k for k, f in self.fields.items() if f.required)

    @property
    def optional(self) -> tuple[str, ...]:
        return tuple(k for k, f in self.fields.items() if not f.required)

    @property
    def defaults(self) -> dict[str, Any]:
        return {k: f.default for k, f in self.fields.items() if f.default is not MISSING}

    def keys(self, doc: Document, y: Node, what: str, example: str,
             missing_hint: str | None = None, *, required: bool = True) -> dict[str, Node]:
        """The entries of the mapping node ``y``: no unknown key, and (unless ``required``
        is false: a configuration whose required keys may come from elsewhere) every
        required key present."""
        return check_keys(doc, y, self.required if required else (), tuple(self.fields),
                          what, example, missing_hint)

    def json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"type": "object", "additionalProperties": False}
        if self.required:
            out["required"] = list(self.required)
        out["properties"] = {k: f.json() for k, f in self.fields.items()}
        return out


def check_keys(doc: Document, y: Node, required: Sequence[str], allowed: Sequence[str],
               what: str, example: str, missing_hint: str | None = None) -> dict[str, Node]:
    """The entries of the mapping node ``y`` (``what``: ``request s1``): the first unknown key
    (in the file's order) or the first missing required key is an error."""
    doc.expect(y, "map", f"a mapping ({what})", f"write it as {example}")
    for key in y.value:
        if key not in allowed:
            raise doc.fail(y.key_lines[key], child(y.path, key), f"unknown key {key!r}",
                           f"{did_you_mean(key, allowed)}allowed keys here: "
                           f"{', '.join(allowed)}", key_path=child(y.path, key))
    for key in required:
        if key not in y.value:
            raise doc.fail(y.line, y.path, f"missing key {key!r}", missing_hint or (
                f"{what} needs: {', '.join(required)}; e.g. {example}"),
                key_path=child(y.path, key))
    return dict(y.value)


@dataclass(frozen=True)
class Schema:
    """A whole file format: its root type and its named definitions."""

    root: Record
    id: str
    title: str
    description: str
    defs: Mapping[str, Type]

    def json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "$id": self.id,
            "title": self.title,
            "description": self.description,
        }
        out.update(self.root.json())
        out["$defs"] = {name: t.json() for name, t in self.defs.items()}
        return out


# ---------------------------------------------------------------- from type hints


def of_hint(tp: Any) -> Scalar:
    """The scalar type of a type hint: ``int`` (never ``bool``), ``float`` (an ``int`` is
    accepted and converted), ``bool``, ``str`` (non-empty), ``X | None``, ``Literal[...]``."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        rest = [a for a in args if a is not type(None)]
        if len(rest) == 1 and len(args) == 2:
            return Nullable(of_hint(rest[0]))
        raise TypeError(f"no schema type for the union {tp!r}")
    if origin is typing.Literal:
        values = typing.get_args(tp)
        if all(isinstance(v, str) for v in values):
            return Enum(tuple(values))
        raise TypeError(f"no schema type for {tp!r}")
    if tp is bool:
        return Boolean()
    if tp is int:
        return Integer()
    if tp is float:
        return Number()
    if tp is str:
        return String(min_length=1)
    raise TypeError(f"no schema type for {tp!r}")


def record_of(cls: type) -> Record:
    """The :class:`Record` of a dataclass: one field per dataclass field, typed from the real
    type hints (:func:`typing.get_type_hints`, not the annotation strings), required when it
    has no default."""
    hints = typing.get_type_hints(cls)
    out: dict[str, Field] = {}
    for f in dataclasses.fields(cls):
        default: Any = MISSING
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        out[f.name] = Field(of_hint(hints[f.name]), required=default is MISSING,
                            default=default)
    return Record(out)
