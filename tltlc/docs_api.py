"""Generate the library API reference (docs/api.md) from the docstrings of ``tltlc.__all__``.

``python -m tltlc.docs_api > docs/api.md`` (``make docs-api``); ``tests/test_api.py`` checks
that the file is current. Only the objects' own docstrings are read (never one inherited
from a base class of another package), so the page does not depend on what else is
installed.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import importlib
import inspect
import re
import textwrap
from typing import Any

import tltlc

# the page's sections: every name of tltlc.__all__ but __version__, each in one section
SECTIONS: list[tuple[str, tuple[str, ...]]] = [
    ("The TLTL language and the automaton",
     ("parse_spec", "parse_formula", "to_text", "robustness", "robustness_batch",
      "compile_formula", "Fspa")),
    ("Worlds, tasks, compiling and planning",
     ("load_world", "World", "load_task", "Task", "compile_text", "CompileResult", "plan",
      "Plan")),
    ("The game", ("VecEnv", "Rewards", "Observation", "Episode", "make_env", "parallel_env",
                  "parallel_env_from_files", "FspaParallelEnv")),
    ("Training and evaluation", ("TrainConfig", "train", "RunResult", "evaluate")),
    ("Errors", ("TltlcError", "SpecError", "WorldError", "TaskError", "ArtifactError",
                "CompileLimitError", "TraceError", "PlanError", "GameError")),
]

_ROLE = re.compile(r":[a-z]+:`~?([^`]+)`")


def _doc(obj: Any) -> str:
    """``obj``'s own docstring, dedented, Sphinx roles (``:func:`x```) as code spans."""
    raw = obj.__doc__ if isinstance(obj.__doc__, str) else ""
    text = inspect.cleandoc(raw) if raw else ""
    return _ROLE.sub(lambda m: f"`{m.group(1)}`", text)


class _Raw:
    """An annotation kept as the text of the source (``from __future__ import annotations``),
    shown without quotes."""

    def __init__(self, text: str) -> None:
        self.text = text

    def __repr__(self) -> str:
        return self.text


def _raw(annotation: Any) -> Any:
    return _Raw(annotation) if isinstance(annotation, str) else annotation


def _signature(name: str, obj: Any) -> str:
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):  # pragma: no cover - builtins without a signature
        return f"{name}(...)"
    params = [p.replace(annotation=_raw(p.annotation)) for p in sig.parameters.values()]
    sig = sig.replace(parameters=params, return_annotation=_raw(sig.return_annotation))
    return f"{name}{sig}"


def _field_docs(cls: type) -> dict[str, str]:
    """The attribute docstrings (a string right after ``name: type = ...``) of a class."""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError, SyntaxError):  # pragma: no cover - no source
        return {}
    body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
    out = {}
    for prev, node in zip(body, body[1:], strict=False):
        if (isinstance(prev, ast.AnnAssign) and isinstance(prev.target, ast.Name)
                and isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)
                and isinstance(node.value.value, str)):
            out[prev.target.id] = " ".join(inspect.cleandoc(node.value.value).split())
    return out


def _fields(cls: Any) -> list[str]:
    docs = _field_docs(cls)
    lines = ["| field | type | default | meaning |", "|---|---|---|---|"]
    for f in dataclasses.fields(cls):
        if f.name.startswith("_"):
            continue
        if f.default is not dataclasses.MISSING:
            default = f"`{f.default!r}`"
        elif f.default_factory is not dataclasses.MISSING:
            default = "(built)"
        else:
            default = "(required)"
        kind = str(f.type).replace("|", "\\|")
        meaning = docs.get(f.name, "").replace("|", "\\|")
        lines.append(f"| `{f.name}` | `{kind}` | {default} | {meaning} |")
    return lines


def _members(cls: type) -> list[tuple[str, Any]]:
    """The public methods and properties that ``cls`` itself defines, in source order."""
    out = []
    for name, value in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(value, (staticmethod, classmethod)):
            value = value.__func__
        if inspect.isfunction(value) or isinstance(value, (property,
                                                           functools.cached_property)):
            out.append((name, value))
    return out


def _entry(name: str) -> list[str]:
    obj = getattr(tltlc, name)
    where = obj.__module__
    lines = [f"### `tltlc.{name}`", ""]
    is_class = inspect.isclass(obj)
    if is_class and dataclasses.is_dataclass(obj):
        lines += [f"Dataclass, from `{where}`.", ""]
    elif is_class and issubclass(obj, BaseException):
        base = obj.__mro__[1].__name__
        lines += [f"Exception (a `{base}`), from `{where}`.", ""]
    else:
        lines += [f"{'Class' if is_class else 'Function'}, from `{where}`.", ""]
        lines += ["```text", _signature(name, obj), "```", ""]
    doc = _doc(obj)
    if doc and not (is_class and dataclasses.is_dataclass(obj) and doc.startswith(name + "(")):
        lines += [doc, ""]
    if is_class and dataclasses.is_dataclass(obj):
        lines += [*_fields(obj), ""]
    if is_class:
        for member, value in _members(obj):
            if isinstance(value, (property, functools.cached_property)):
                lines += [f"- `{name}.{member}` (property)"]
            else:
                lines += [f"- `{name}.{_signature(member, value)}`"]
            text = _doc(value.fget if isinstance(value, property) else value)
            if text:
                lines += ["", textwrap.indent(text, "  ")]
            lines += [""]
    return lines


def api_reference() -> str:
    """The Markdown of docs/api.md."""
    listed = [n for _, names in SECTIONS for n in names]
    public = [n for n in tltlc.__all__ if n != "__version__"]
    if sorted(listed) != sorted(public):
        raise ValueError(f"SECTIONS and tltlc.__all__ differ: {set(listed) ^ set(public)}")
    parts = ["# Library API reference", "",
             "Generated from the docstrings by `python -m tltlc.docs_api > docs/api.md`",
             "(`make docs-api`); a test checks that it is current.", "",
             "`import tltlc` gives every name below (`tltlc.__all__`); each is imported on",
             "first use, so `import tltlc` alone loads neither numpy nor the learners. The",
             "PettingZoo adapter is described in [pettingzoo.md](pettingzoo.md), the",
             "command line in [cli.md](cli.md).", ""]
    for title, names in SECTIONS:
        parts += [f"## {title}", ""]
        for name in names:
            importlib.import_module(getattr(tltlc, name).__module__)
            parts += _entry(name)
    while parts and parts[-1] == "":
        parts.pop()
    return "\n".join(line.rstrip() for line in parts) + "\n"


if __name__ == "__main__":
    print(api_reference(), end="")
