"""Settings declared once: a dataclass field with its bound, its flat name and its flag.

Every training setting is a field of a frozen dataclass, the group it belongs to (the run,
the reward, the observation, the policy graphs, one learner's ``Config``), written as

    lr: float = knob(0.02, gt=0, flag="--lr", help="PPO's Adam step size")
    \"\"\"PPO: Adam step size.\"\"\"

The string under the field is its documentation (:func:`field_docs`). :func:`knob` records
what the rest of tltlc derives from the field (:mod:`tltlc.learn.config` builds the flat
settings of train.yaml, sweep files and config.json, their schema, the checks, the
``tltlc train`` options and the documentation table from these declarations):

- ``flat``: its name in the flat files (default: the group's prefix and the field's name);
- bounds ``ge``, ``gt``, ``le``, ``lt``, or ``choices`` (with the ``noun`` an unknown value
  is named by), or ``parse``, a function that raises :class:`~tltlc.errors.TltlcError`
  for a text it refuses;
- ``flag`` (and ``help``, its short help): an option of ``tltlc train``;
- ``before``: the value that runs written before the setting existed were trained with
  (their config.json lacks it, and reading them gives this value, never today's default);
  with ``added``, the tltlc version that introduced it: a config.json written by an older
  tltlc may lack it, one written since may not (a missing key is damage). Without
  ``added``, only runs of run format 1 may lack it.

This module imports nothing heavy. It is of the base layer: the game's reward constants
(:class:`~tltlc.game.rewards.RewardParams`) are declared with it too.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import math
import textwrap
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .errors import TltlcError

KNOB = "tltlc.knob"


class _Unset:
    def __repr__(self) -> str:
        return "UNSET"


UNSET: Any = _Unset()


@dataclass(frozen=True)
class Knob:
    """What a setting declares beyond its type and default (module docstring)."""

    flat: str | None = None
    flag: str | None = None
    help: str | None = None
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    choices: tuple[str, ...] = ()
    noun: str = "value"
    parse: Callable[[str], Any] | None = None
    before: Any = UNSET
    added: str | None = None
    complete: str | None = None   # the command line's completion: "reward", "observation"

    def problem(self, name: str, value: Any) -> tuple[str, str | None] | None:
        """``(message, hint)`` when ``value`` of the setting ``name`` is out of bounds."""
        bounded = any(b is not None for b in (self.ge, self.gt, self.le, self.lt))
        if bounded:
            if isinstance(value, bool) or not isinstance(value, int | float):
                return f"must be a number, got {value!r}", None
            if isinstance(value, float) and not math.isfinite(value):
                return f"must be a finite number, got {value!r}", None
        if self.choices and value not in self.choices:
            return (f"unknown {self.noun} {value!r}",
                    f"{name} is one of " + ", ".join(self.choices))
        if self.parse is not None:
            try:
                self.parse(value)
            except TltlcError as exc:
                return exc.message, exc.hint
        lo, hi = self._interval()
        if lo is not None and hi is not None:
            if not (_above(value, self.ge, self.gt) and _below(value, self.le, self.lt)):
                return f"must lie in {lo}{self._num(self.ge, self.gt)}, " \
                       f"{self._num(self.le, self.lt)}{hi}, got {value}", None
            return None
        if self.ge is not None and not value >= self.ge:
            if self.ge == 1:
                return f"must be at least 1, got {value}", None
            return f"must be >= {self._num(self.ge, None)}, got {value}", None
        if self.gt is not None and not value > self.gt:
            return f"must be > {self._num(self.gt, None)}, got {value}", None
        if self.le is not None and not value <= self.le:
            return f"must be <= {self._num(self.le, None)}, got {value}", None
        if self.lt is not None and not value < self.lt:
            return f"must be < {self._num(self.lt, None)}, got {value}", None
        return None

    def _interval(self) -> tuple[str | None, str | None]:
        lo = "[" if self.ge is not None else "(" if self.gt is not None else None
        hi = "]" if self.le is not None else ")" if self.lt is not None else None
        return lo, hi

    @staticmethod
    def _num(a: float | None, b: float | None) -> str:
        x = a if a is not None else b
        return f"{x:g}" if isinstance(x, float) else str(x)

    def bounds_text(self) -> str:
        """The bound in words, for the documentation table (``> 0``, ``[0, 1]``)."""
        if self.choices:
            return ", ".join(f"`{c}`" for c in self.choices)
        lo, hi = self._interval()
        if lo is not None and hi is not None:
            return (f"{lo}{self._num(self.ge, self.gt)}, {self._num(self.le, self.lt)}{hi}")
        for sign, v in ((">=", self.ge), (">", self.gt), ("<=", self.le), ("<", self.lt)):
            if v is not None:
                return f"{sign} {self._num(v, None)}"
        return ""


def _above(v: Any, ge: float | None, gt: float | None) -> bool:
    return bool(v >= ge) if ge is not None else bool(v > gt)


def _below(v: Any, le: float | None, lt: float | None) -> bool:
    return bool(v <= le) if le is not None else bool(v < lt)


def knob(default: Any, **declared: Any) -> Any:
    """A dataclass field with its default and its :class:`Knob`."""
    return dataclasses.field(default=default, metadata={KNOB: Knob(**declared)})


def like(cls: type, name: str, **changes: Any) -> Any:
    """A field declared as the field ``name`` of the dataclass ``cls`` (its default and
    bounds; ``changes`` to its :class:`Knob`, e.g. a flag): one declaration for a setting
    that two dataclasses hold (the training's reward settings and the env's constants)."""
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    return dataclasses.field(default=f.default,
                             metadata={KNOB: dataclasses.replace(knob_of(f), **changes)})


def check_fields(obj: Any) -> tuple[str, str, str | None] | None:
    """The first field of the dataclass instance ``obj`` out of its knob's bounds, as
    ``(name, message, hint)`` (None: all within; a None value is not checked)."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if value is None:
            continue
        problem = knob_of(f).problem(f.name, value)
        if problem is not None:
            return f.name, problem[0], problem[1]
    return None


def knob_of(f: dataclasses.Field) -> Knob:
    """The :class:`Knob` of a field (an empty one for a field declared without)."""
    return f.metadata.get(KNOB) or Knob()


def field_docs(cls: type) -> dict[str, str]:
    """The attribute docstrings of a dataclass (a string right after ``name: type = ...``),
    whitespace folded; those of the classes it extends too (its own win)."""
    out: dict[str, str] = {}
    for base in reversed(cls.__mro__[1:]):
        if dataclasses.is_dataclass(base):
            out.update(_own_field_docs(base))
    out.update(_own_field_docs(cls))
    return out


def _own_field_docs(cls: type) -> dict[str, str]:
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError, SyntaxError):  # pragma: no cover - no source
        return {}
    body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
    out: dict[str, str] = {}
    for a, b in zip(body, body[1:], strict=False):
        if (isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name)
                and isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant)
                and isinstance(b.value.value, str)):
            out[a.target.id] = " ".join(b.value.value.split())
    return out
