"""tltlc: a TLTL specification compiler and trainer for teams of robots."""

from __future__ import annotations

__version__ = "0.1.0"

from .automata.fspa import Fspa, compile_formula
from .logic.parse import parse_formula, parse_spec
from .logic.printer import to_text
from .logic.robustness import robustness, robustness_batch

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
