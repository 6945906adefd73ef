"""Scripting tltlc (docs/cli.md, "Scripts and CI"): under --json a failure is one JSON
object on stdout; `evaluate --json` of one run is an object; option values complete."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tltlc import cli
from tltlc.cli import app

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "specs/paper/spec.tltl"
WORLD = ROOT / "specs/paper/world.yaml"
KEYS = {"file", "line", "column", "message", "hint", "exit_code"}
# `spec F (a &`: the '(' that is never closed is the 8th character of line 1
BAD_SPEC = "spec F (a &\n"
BAD_AT = (1, 8)


def invoke(*args: object, **kw):
    return CliRunner().invoke(app, [str(a) for a in args], **kw)


def the_error(stdout: str) -> dict:
    """stdout is exactly one JSON object, {"error": {...}} with the six keys."""
    obj = json.loads(stdout)   # one document: json.loads refuses anything after it
    assert isinstance(obj, dict) and set(obj) == {"error"}, obj
    assert set(obj["error"]) == KEYS, obj
    return obj["error"]


@pytest.fixture
def bad_spec(tmp_path: Path) -> Path:
    path = tmp_path / "bad.tltl"
    path.write_text(BAD_SPEC)
    return path


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("json") / "run"
    done = invoke("train", "--spec", SPEC, "--world", WORLD, "--episodes", 16, "--seeds", 1,
                  "--out", out, "--quiet")
    assert done.exit_code == 0, done.stderr
    return out


# --------------------------------------------------------------------- errors as JSON


@pytest.mark.parametrize("args", [
    ["compile", "{spec}", "--json", "-o", "{tmp}/out"],
    ["plan", "{spec}", "--world", WORLD, "--json"],
    ["check", "{spec}", "--world", WORLD, "--json"],
    ["check", "{spec}", "--world", WORLD, "--format", "json"],
], ids=lambda a: " ".join(map(str, a[:1] + a[-2:])))
def test_a_bad_spec_is_one_json_object_with_its_place(bad_spec, tmp_path, args):
    done = invoke(*[str(a).format(spec=bad_spec, tmp=tmp_path) for a in args])
    assert done.exit_code == 2, done.stderr
    err = the_error(done.stdout)
    assert (err["file"], err["line"], err["column"]) == (str(bad_spec), *BAD_AT)
    assert err["exit_code"] == 2
    assert "parenthesis" in err["message"] and err["hint"]
    # the usual message is still on stderr, and names the same place and text
    assert done.stderr.startswith(f"{bad_spec}:1:8: error: {err['message']}")


def test_without_json_a_failure_leaves_stdout_empty(bad_spec):
    done = invoke("check", bad_spec, "--world", WORLD)
    assert done.exit_code == 2 and done.stdout == ""
    done = invoke("plan", bad_spec, "--world", WORLD, "--bogus")
    assert done.exit_code == 2 and done.stdout == ""


def test_a_bad_world_names_the_world_file_and_line(tmp_path):
    world = tmp_path / "w.yaml"
    world.write_text("agents: [\n")   # the list is never closed: the end is on line 2
    done = invoke("plan", SPEC, "--world", world, "--json")
    assert done.exit_code == 2
    err = the_error(done.stdout)
    assert err["file"] == str(world) and err["line"] == 2 and err["exit_code"] == 2


@pytest.mark.parametrize("args, says", [
    (["evaluate", "{run}", "--episodes", "0", "--json"], "--episodes"),
    (["plan", SPEC, "--json"], "--world"),                    # a missing option
    (["check", SPEC, "--world", WORLD, "--json", "--bogus"], "--bogus"),
])
def test_a_usage_error_is_a_json_object_too(run_dir, args, says):
    done = invoke(*[str(a).format(run=run_dir) for a in args])
    assert done.exit_code == 2
    err = the_error(done.stdout)
    assert says in err["message"] and err["exit_code"] == 2
    assert err["file"] is None and err["line"] is None
    assert err["hint"] == f"see `tltlc {args[0]} --help`"


def test_evaluate_of_a_missing_run_is_a_json_object(tmp_path):
    done = invoke("evaluate", tmp_path / "nope", "--json")
    assert done.exit_code == 2
    err = the_error(done.stdout)
    assert "config.json" in err["message"] and err["exit_code"] == 2


def test_an_internal_error_is_a_json_object_with_exit_code_70(run_dir, tmp_path,
                                                                monkeypatch):
    from tltlc.learn import evaluate

    def boom(*args, **kw):
        raise RuntimeError("a planted bug")

    monkeypatch.setattr(evaluate, "evaluate_main", boom)
    done = invoke("evaluate", run_dir, "--json", env={"XDG_STATE_HOME": str(tmp_path)})
    assert done.exit_code == 70
    err = the_error(done.stdout)
    assert err["exit_code"] == 70 and "RuntimeError: a planted bug" in err["message"]
    assert "internal error" in done.stderr and list((tmp_path / "tltlc").iterdir())


def test_the_real_streams_carry_one_object_even_with_stderr_closed(bad_spec, tmp_path):
    """A CI step that keeps stdout alone: the object is all of it, exit code 2."""
    cmd = [sys.executable, "-m", "tltlc", "compile", str(bad_spec), "--json", "-o",
           str(tmp_path / "out")]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert the_error(done.stdout)["line"] == 1 and "error:" in done.stderr
    closed = subprocess.run(cmd, cwd=ROOT, stdout=subprocess.PIPE, text=True, timeout=60,
                            preexec_fn=lambda: os.close(2))
    assert closed.returncode == 2
    assert the_error(closed.stdout)["column"] == 8


# ------------------------------------------------------------------ evaluate --json


def test_evaluate_json_is_an_object_for_one_run_and_a_list_for_several(run_dir):
    one = json.loads(invoke("evaluate", run_dir, "--episodes", 1, "--json").stdout)
    assert isinstance(one, dict) and one["seeds"] == 1 and one["episodes_trained"] == 16
    two = json.loads(invoke("evaluate", run_dir, run_dir, "--episodes", 1, "--json").stdout)
    assert isinstance(two, list) and len(two) == 2 and two[0]["seeds"] == 1


# ------------------------------------------------------------------------- completion


def complete(*words: str) -> list[str]:
    """What bash completion offers for the last of ``words`` (in process, as Click does)."""
    line = ["tltlc", *words]
    env = {"_TLTLC_COMPLETE": "complete_bash", "COMP_WORDS": " ".join(line),
           "COMP_CWORD": str(len(line) - 1)}
    done = CliRunner().invoke(app, [], prog_name="tltlc", env=env)
    assert done.exit_code == 0, done.output
    return done.stdout.split()


def test_option_values_complete():
    assert complete("train", "--algo", "") == ["ppo", "gaps", "qlearning"]
    assert complete("train", "--algo", "q") == ["qlearning"]
    assert complete("compile", "--format", "") == ["json", "dot", "hoa"]
    assert complete("check", "--format", "") == ["text", "json", "github"]
    assert complete("sweep", "s.yaml", "--executor", "") == ["local", "ray"]
    assert complete("render", "fspa", "f.json", "--style", "s") == ["summary"]
    # combinations complete term by term, never repeating a term
    assert complete("train", "--reward", "original+r") == ["original+robustness",
                                                           "original+rho"]
    assert "original+original" not in complete("train", "--reward", "original+")
    assert complete("train", "--observation", "") == ["auto", "vertex"]
    assert complete("train", "--observation", "v") == ["vertex"]
    assert complete("train", "--observation", "vertex+services+") == [
        "vertex+services+clock"]


def test_completed_values_are_the_librarys_own():
    """cli.py writes the lists out (no numpy at start-up): they must be what is accepted."""
    from tltlc.compile import FORMATS
    from tltlc.game.rewards import OBSERVATION_PARTS, TERMS, parse_observation, parse_reward
    from tltlc.learn.algos import algorithms
    from tltlc.render.fspa import STYLES
    from tltlc.sweep.executors import EXECUTORS

    assert set(cli.COMPILE_FORMATS) == set(FORMATS)
    assert cli.ALGOS == tuple(n for n, a in algorithms().items() if a.trainable)  # generated
    assert cli.REWARD_TERMS == TERMS and cli.OBSERVATION_PARTS == OBSERVATION_PARTS
    assert set(cli.STYLES) == set(STYLES) and set(cli.EXECUTORS) == set(EXECUTORS)
    for text in complete("train", "--reward", "original+"):
        parse_reward(text)
    for text in complete("train", "--observation", "vertex+"):
        parse_observation(text)
