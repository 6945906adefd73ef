"""tltlc: a TLTL specification compiler and trainer for teams of robots."""

from __future__ import annotations

__version__ = "0.1.0"

from typing import TYPE_CHECKING, Any

# The public API is imported lazily, so that `tltlc compile` never pays for numpy.
_EXPORTS = {
    "Fspa": "tltlc.automata.fspa",
    "compile_formula": "tltlc.automata.fspa",
    "parse_formula": "tltlc.logic.parse",
    "parse_spec": "tltlc.logic.parse",
    "to_text": "tltlc.logic.printer",
    "robustness": "tltlc.logic.robustness",
    "robustness_batch": "tltlc.logic.robustness",
}

if TYPE_CHECKING:
    from .automata.fspa import Fspa, compile_formula
    from .logic.parse import parse_formula, parse_spec
    from .logic.printer import to_text
    from .logic.robustness import robustness, robustness_batch


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'tltlc' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(module), name)

__all__ = [
    "Fspa",
    "__version__",
    "compile_formula",
    "parse_formula",
    "parse_spec",
    "robustness",
    "robustness_batch",
    "to_text",
]
