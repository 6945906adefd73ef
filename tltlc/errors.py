"""One exception tree for the whole library.

Library code raises these; only :mod:`tltlc.cli` turns them into messages and exit codes.
Every error knows how to render itself as one clear block: ``file:line:col: error: message``,
the offending source line with a caret, and a hint.
"""

from __future__ import annotations

from dataclasses import dataclass

ECHO_WIDTH = 160
"""The most characters of a source line an error shows (a window around the column)."""


@dataclass(frozen=True)
class Location:
    """A place in a source file (1-based line and column)."""

    path: str
    line: int | None = None
    column: int | None = None
    source_line: str | None = None
    end_column: int | None = None

    def prefix(self) -> str:
        parts = [self.path]
        if self.line is not None:
            parts.append(str(self.line))
            if self.column is not None:
                parts.append(str(self.column))
        return ":".join(parts)


class TltlcError(Exception):
    """Base of every error tltlc reports to a user."""

    exit_code = 2

    def __init__(self, message: str, *, location: Location | None = None, hint: str | None = None):
        super().__init__(message)
        self.message = message
        self.location = location
        self.hint = hint

    def render(self) -> str:
        """The full user-facing text: one headline, then context lines."""
        where = self.location.prefix() + ": " if self.location else ""
        lines = [f"{where}error: {self.message}"]
        loc = self.location
        if loc is not None and loc.source_line is not None and loc.column is not None:
            src = loc.source_line.rstrip("\r\n")
            width = 1
            if loc.end_column is not None and loc.end_column > loc.column:
                width = loc.end_column - loc.column
            start = loc.column - 1
            if len(src) > ECHO_WIDTH:  # a huge line: show a window around the column
                lo = max(0, min(start - ECHO_WIDTH // 2, len(src) - ECHO_WIDTH))
                head, tail = ("..." if lo else ""), ("..." if lo + ECHO_WIDTH < len(src) else "")
                src = head + src[lo: lo + ECHO_WIDTH] + tail
                start = start - lo + len(head)
                width = max(1, min(width, len(src) - start))
            lines.append("    " + src)
            pad = "".join(ch if ch == "\t" else " " for ch in src[:start])
            lines.append("    " + pad + "^" * width)
        if self.hint:
            lines.append(f"hint: {self.hint}")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.render()


class SpecError(TltlcError):
    """A malformed TLTL specification (syntax, names, definitions)."""


class CompileLimitError(TltlcError):
    """The automaton construction exceeded a user-set bound (``--max-states``)."""


class ArtifactError(TltlcError):
    """A missing, unreadable or incompatible artifact or auxiliary input file."""


class TraceError(TltlcError):
    """A trace given to the robustness functions does not fit the formula."""


class WorldError(TltlcError):
    """A malformed world file, or a spec predicate that a world cannot evaluate."""


class PlanError(TltlcError):
    """A world search (planner, world energy, world checks) exceeded ``--max-states``, or a
    world and an automaton that the search cannot combine."""


class TaskError(TltlcError):
    """A task with nothing to learn: unsatisfiable, decided by the world's first state
    (already satisfied, or already in the trap), or proved unrealizable by the planner."""
