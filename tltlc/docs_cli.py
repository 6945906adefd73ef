"""Generate the CLI reference (docs/cli.md) from the Typer app itself.

``python -m tltlc.docs_cli > docs/cli.md``; ``tests/test_docs.py`` checks the file is current.
"""

from __future__ import annotations

import os

from typer.testing import CliRunner

from .cli import app

COMMANDS = [[], ["compile"], ["plan"], ["check"], ["train"], ["evaluate"], ["sweep"],
            ["render"],
            ["render", "fspa"], ["render", "world"], ["render", "curves"]]


SCRIPTS = """\
## Scripts and CI

- **Errors as JSON.** With `--json` (`compile`, `plan`, `check`, also `check --format json`,
  `evaluate`), a failure prints exactly one JSON object on stdout, besides the usual message
  on stderr, and exits with the same code:

  ```text
  {"error": {"file": "spec.tltl", "line": 1, "column": 8,
             "message": "unbalanced parenthesis: this '(' is never closed",
             "hint": "add the missing ')'", "exit_code": 2}}
  ```

  `file`, `line`, `column` and `hint` are `null` where unknown. This covers bad input (exit
  code 2), usage errors that the option parser reports (an unknown option, a bad value, a
  missing argument: exit code 2, `hint` names the command's `--help`) and internal errors
  (exit code 70: the message names the exception, the line on stderr the crash report).
  A successful call, and findings (`check`, exit code 1) or a task that is not realizable
  (`plan`, exit code 1), print their usual JSON, which has no `error` key at the top. A
  standard output that cannot be written gets nothing more (exit code 2, or 141 when its
  reader went away), nor does Ctrl-C (exit code 130). `train` and `sweep`, which always
  print a JSON summary, have no `--json`: their errors are on stderr alone.
- **`evaluate --json`** prints the report of one run as an object, and a list of reports
  for several runs (decided by the number of run folders given). This is a change for
  scripts: it used to be a list even for one run, so a script that read `[0]` of one
  run's output must read the object itself (or accept both).
- **Completion.** `tltlc --install-completion` sets up completion for your shell; the
  values of `--algo`, `--format`, `--reward` (term by term), `--observation`, `--executor`
  and `--style` complete as well as commands and options.
- **Exit codes** are listed at the end of `tltlc --help` (below).
"""


def cli_reference() -> str:
    env = {"COLUMNS": "100", "TERM": "dumb", "NO_COLOR": "1"}
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        parts = ["# CLI reference", "",
                 "Generated from the Typer app by `python -m tltlc.docs_cli > docs/cli.md`;",
                 "a test checks that it is current.", "", SCRIPTS]
        for words in COMMANDS:
            result = CliRunner().invoke(app, [*words, "--help"], prog_name="tltlc",
                                        env=env, terminal_width=100)
            title = " ".join(["tltlc", *words])
            text = "\n".join(line.rstrip() for line in result.output.strip().splitlines())
            parts += [f"## `{title}`", "", "```text", text, "```", ""]
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return "\n".join(parts)


if __name__ == "__main__":
    print(cli_reference(), end="")
