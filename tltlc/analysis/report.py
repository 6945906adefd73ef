"""The findings of ``tltlc check`` and their three output formats (text, JSON, GitHub)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass

SEVERITIES = ("error", "warning", "info")
FORMATS = ("text", "json", "github")


@dataclass(frozen=True)
class Finding:
    severity: str          # "error" | "warning" | "info"
    code: str              # e.g. "vacuous-in-world"
    message: str
    file: str
    line: int | None = None
    column: int | None = None
    end_line: int | None = None
    end_column: int | None = None
    subformula: str | None = None    # the source text of the sub-formula
    replacement: bool | None = None  # the constant that replaces it without a change

    def to_json(self) -> dict:
        return {"severity": self.severity, "code": self.code, "message": self.message,
                "file": self.file, "line": self.line, "column": self.column,
                "end_line": self.end_line, "end_column": self.end_column,
                "subformula": self.subformula, "replacement": self.replacement}


def summary(findings: Sequence[Finding]) -> dict[str, int]:
    return {"errors": sum(f.severity == "error" for f in findings),
            "warnings": sum(f.severity == "warning" for f in findings),
            "infos": sum(f.severity == "info" for f in findings)}


def format_text(findings: Sequence[Finding], source: str | None = None) -> str:
    """``file:line:col: severity: message [code]``, the source line with carets when
    ``source`` (the spec text) is given, then a count line."""
    lines_of = source.split("\n") if source else []
    out = []
    for f in findings:
        where = f.file + (f":{f.line}:{f.column}" if f.line is not None else "")
        out.append(f"{where}: {f.severity}: {f.message} [{f.code}]")
        if f.line is not None and f.column is not None and 0 < f.line <= len(lines_of):
            src = lines_of[f.line - 1].rstrip("\r")
            width = 1
            if f.end_line == f.line and f.end_column and f.end_column > f.column:
                width = f.end_column - f.column
            pad = "".join(ch if ch == "\t" else " " for ch in src[: f.column - 1])
            out.append("    " + src)
            out.append("    " + pad + "^" * width)
    n = summary(findings)
    out.append(f"{n['errors']} error{'s' * (n['errors'] != 1)}, "
               f"{n['warnings']} warning{'s' * (n['warnings'] != 1)}, "
               f"{n['infos']} info{'s' * (n['infos'] != 1)}")
    return "\n".join(out) + "\n"


def format_json(findings: Sequence[Finding], *, spec_path: str | None = None,
                world_path: str | None = None) -> str:
    obj = {"format": "tltlc.check", "version": 1, "spec": spec_path, "world": world_path,
           "summary": summary(findings), "findings": [f.to_json() for f in findings]}
    return json.dumps(obj, indent=2, ensure_ascii=False) + "\n"


def _gh_escape(text: str, prop: bool = False) -> str:
    text = text.replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A")
    if prop:
        text = text.replace(":", "%3A").replace(",", "%2C")
    return text


def format_github(findings: Sequence[Finding]) -> str:
    """GitHub Actions workflow commands: ``::error file=F,line=L,col=C,...::message``."""
    kind = {"error": "error", "warning": "warning", "info": "notice"}
    out = []
    for f in findings:
        props = [f"file={_gh_escape(f.file, True)}"]
        if f.line is not None:
            props.append(f"line={f.line}")
            if f.column is not None:
                props.append(f"col={f.column}")
            if f.end_line is not None:
                props.append(f"endLine={f.end_line}")
            if f.end_column is not None:
                props.append(f"endColumn={f.end_column}")
        props.append(f"title={_gh_escape('tltlc ' + f.code, True)}")
        out.append(f"::{kind[f.severity]} {','.join(props)}::{_gh_escape(f.message)}")
    return "\n".join(out) + ("\n" if out else "")


def exit_code(findings: Sequence[Finding], strict: bool = False) -> int:
    """0 when clean; 1 on errors, or with ``strict`` on warnings too."""
    if any(f.severity == "error" for f in findings):
        return 1
    if strict and any(f.severity == "warning" for f in findings):
        return 1
    return 0
