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


def cli_reference() -> str:


    env = {"COLUMNS": "100", "TERM": "dumb", "NO_COLOR": "1"}
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        parts = ["# CLI reference", "",
                 "Generated from the Typer app by `python -m tltlc.docs_cli > docs/cli.md`;",
                 "a test checks that it is current.", ""]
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
