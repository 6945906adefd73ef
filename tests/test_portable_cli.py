"""Portable runs and command-line habits (issue 13, items 6 and 7).

- A run's ``config.json`` stores its input paths relative to the run folder: a project moved
  after training still evaluates, renders (``render world --run``) and resumes from its new
  place; ``--spec`` / ``--world`` point to inputs that moved elsewhere, checked by hash (a
  changed file is refused, naming it). Older runs with absolute paths still read.
- ``train`` refuses the flags its learner would ignore, naming the ones it takes; PPO's
  learning rate and step cost are flags; ``--help`` shows the defaults and every option has
  a description; ``--spec -`` is refused with a hint that is right.
- The README's tour (its ``$`` lines in console blocks) runs as written, with the venv's
  ``bin`` on PATH, in a copy of ``specs/``: each command exits 0 unless its line ends with
  ``# exit N``, and every line shown below it is printed (``...`` stands for any lines, a
  line ending in ``...`` for any end of line).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import click
import pytest
import typer
from typer.testing import CliRunner

from tests.test_run_ties import as_old_run
from tltlc.cli import app
from tltlc.learn import TrainConfig
from tltlc.learn.train import TrainingInterrupted, train

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "specs" / "paper"


def invoke(args: list[str], **kw):
    return CliRunner().invoke(app, [str(a) for a in args], prog_name="tltlc", **kw)


def ok(args: list[str], **kw):
    result = invoke(args, **kw)
    assert result.exit_code == 0, result.output
    return result


def refused(args: list[str], **kw):
    result = invoke(args, **kw)
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    return result


def project(root: Path) -> Path:
    """A project folder holding the paper's spec and world (copies)."""
    root.mkdir(parents=True)
    shutil.copy(PAPER / "spec.tltl", root / "spec.tltl")
    shutil.copy(PAPER / "world.yaml", root / "world.yaml")
    return root


def interrupted_run(proj: Path) -> Path:
    """A run of 2 seeds x 32 episodes in ``proj/runs/a``, stopped after 16 episodes."""
    run = proj / "runs" / "a"
    cfg = TrainConfig.of(spec=str(proj / "spec.tltl"), world=str(proj / "world.yaml"), seeds=2,
                      episodes=32, checkpoint_every=16)

    def stop(e: int) -> None:
        if e >= 16:
            raise KeyboardInterrupt

    with pytest.raises(TrainingInterrupted):
        train(cfg, run, progress=False, on_episode=stop)
    assert (run / "checkpoint.npz").exists() and not (run / "policy.npz").exists()
    return run


def test_config_json_stores_paths_relative_to_the_run(tmp_path):
    proj = project(tmp_path / "p")
    run = proj / "run"
    ok(["train", "--spec", proj / "spec.tltl", "--world", proj / "world.yaml", "--seeds", "1",
        "--episodes", "16", "--lr", "0.02", "--step-cost", "0.1", "--out", run, "--quiet"])
    conf = json.loads((run / "config.json").read_text())["config"]
    assert conf["spec"] == "../spec.tltl" and conf["world"] == "../world.yaml"
    assert conf["ppo_lr"] == 0.02 and conf["step_cost"] == 0.1   # the new flags


def test_moved_project_evaluates_renders_and_resumes(tmp_path):
    run = interrupted_run(project(tmp_path / "old"))
    new = tmp_path / "moved" / "new"
    new.parent.mkdir()
    shutil.move(str(tmp_path / "old"), str(new))
    run = new / "runs" / "a"
    ok(["train", "--resume", "--out", run, "--quiet"])                  # resume from the new place
    assert (run / "policy.npz").exists()
    ok(["evaluate", run, "--episodes", "2"])
    out = ok(["render", "world", new / "world.yaml", "--run", run, "--seed", "0",
              "-o", new / "t.png"])
    assert "seed 0" in out.stdout and (new / "t.png").exists()
    ok(["train", "--resume", "--out", run, "--quiet"])                  # finished: nothing changes


def test_inputs_moved_elsewhere_are_given_and_checked_by_hash(tmp_path):
    run = interrupted_run(project(tmp_path / "p"))
    lone = tmp_path / "elsewhere" / "run"
    shutil.move(str(run), str(lone))
    inputs = project(tmp_path / "inputs")
    spec, world = inputs / "spec.tltl", inputs / "world.yaml"
    shutil.rmtree(tmp_path / "p")

    result = refused(["train", "--resume", "--out", lone, "--quiet"])   # its inputs are gone
    assert "spec.tltl: no such spec file" in result.stderr
    ok(["train", "--resume", "--out", lone, "--quiet", "--spec", spec, "--world", world])
    ok(["evaluate", lone, "--episodes", "1"])      # the resume recorded where they are now
    ok(["evaluate", lone, "--episodes", "2", "--spec", spec, "--world", world])
    ok(["render", "world", world, "--run", lone, "--spec", spec, "-o", tmp_path / "t.png"])

    changed = tmp_path / "changed"
    changed.mkdir()
    (changed / "spec.tltl").write_text(spec.read_text() + "# a comment\n")
    (changed / "world.yaml").write_text(world.read_text() + "# a comment\n")
    for args in (["evaluate", lone, "--spec", changed / "spec.tltl", "--world", world],
                 ["train", "--resume", "--out", lone, "--spec", changed / "spec.tltl"],
                 ["render", "world", world, "--run", lone, "--spec", changed / "spec.tltl"]):
        err = refused(args).stderr
        assert f"{changed / 'spec.tltl'}: not the spec file the run {lone} was trained on" \
            in err, err
    err = refused(["evaluate", lone, "--spec", spec, "--world", changed / "world.yaml"]).stderr
    assert "not the world file the run" in err, err
    err = refused(["evaluate", lone, "--spec", "-", "--world", world]).stderr
    assert "not from stdin" in err and "--spec SPEC" in err, err


def test_a_resume_with_inputs_elsewhere_records_their_paths(tmp_path):
    run = interrupted_run(project(tmp_path / "p"))
    lone = tmp_path / "elsewhere" / "run"
    shutil.move(str(run), str(lone))
    inputs = project(tmp_path / "inputs")
    shutil.rmtree(tmp_path / "p")
    before = json.loads((lone / "config.json").read_text())
    ok(["train", "--resume", "--out", lone, "--quiet", "--spec", inputs / "spec.tltl",
        "--world", inputs / "world.yaml"])
    after = json.loads((lone / "config.json").read_text())
    assert after["config"]["spec"] == "../../inputs/spec.tltl"    # relative to the run
    assert after["config"]["world"] == "../../inputs/world.yaml"
    assert after["sha256"] == before["sha256"]                     # the same files
    before["config"].update(spec=after["config"]["spec"], world=after["config"]["world"])
    assert after == before                                         # nothing else changed
    ok(["evaluate", lone, "--episodes", "2"])
    # a finished run stays byte-identical, even with the inputs given elsewhere again
    copy = project(tmp_path / "again")
    files = {p.name: p.read_bytes() for p in lone.iterdir()}
    ok(["train", "--resume", "--out", lone, "--quiet", "--spec", copy / "spec.tltl",
        "--world", copy / "world.yaml"])
    assert {p.name: p.read_bytes() for p in lone.iterdir()} == files


def test_missing_or_changed_run_inputs_name_the_file_and_the_flags(tmp_path):
    proj = project(tmp_path / "p")
    run = proj / "run"
    ok(["train", "--spec", proj / "spec.tltl", "--world", proj / "world.yaml", "--seeds", "1",
        "--episodes", "8", "--out", run, "--quiet"])
    for what, name, flag in (("spec", "spec.tltl", "--spec FILE"),
                             ("world", "world.yaml", "--world FILE")):
        moved = proj / (name + ".away")
        (proj / name).rename(moved)
        err = refused(["evaluate", run, "--episodes", "1"]).stderr
        head, hint = err.splitlines()[0], err.splitlines()[1]
        assert head == (f"error: {run}: the run's {what} file {(proj / name).resolve()} is "
                        "missing (config.json records it relative to the run folder)"), err
        assert flag in hint and "checked by hash" in hint, hint
        assert len(err.strip().splitlines()) == 2, err
        moved.rename(proj / name)
    (proj / "spec.tltl").write_text((proj / "spec.tltl").read_text() + "# a comment\n")
    err = refused(["evaluate", run, "--episodes", "1"]).stderr
    assert "the spec file changed since the run was trained" in err, err
    assert "--spec FILE" in err and "checked by hash" in err, err


def test_older_runs_with_absolute_paths_still_read(tmp_path):
    proj = project(tmp_path / "p")
    run = interrupted_run(proj)
    path = run / "config.json"
    meta = json.loads(path.read_text())
    meta["config"].update(spec=str(proj / "spec.tltl"), world=str(proj / "world.yaml"))
    path.write_text(json.dumps(meta))
    ok(["train", "--resume", "--out", run, "--quiet"])
    ok(["evaluate", run, "--episodes", "1"])


def test_runs_from_before_the_observation_setting_keep_their_meaning(tmp_path):
    """A run folder written before ``observation``, ``ppo_advantage``, ``ppo_lambda`` and
    ``ppo_lazy`` existed records none of them: it is read with the values it was trained
    with (the vertex alone, Monte-Carlo advantages, dense Adam), not today's defaults."""
    proj = project(tmp_path / "p")
    run = proj / "runs" / "old"
    cfg = TrainConfig.of(spec=str(proj / "spec.tltl"), world=str(proj / "world.yaml"), seeds=2,
                      episodes=16, reward="original+phi", memory=4, observation="vertex",
                      ppo_advantage="mc", ppo_lazy=False)
    train(cfg, run, progress=False)
    as_old_run(run)   # the files of run format 1, as tltlc wrote them then
    path = run / "config.json"
    meta = json.loads(path.read_text())
    for key in ("observation", "ppo_advantage", "ppo_lambda", "ppo_lazy"):
        del meta["config"][key]
    path.write_text(json.dumps(meta))
    before = (run / "policy.npz").read_bytes()
    report = json.loads(ok(["evaluate", run, "--episodes", "1", "--json"]).stdout)
    assert report[0]["seeds"] == 2 if isinstance(report, list) else report["seeds"] == 2
    ok(["train", "--resume", "--out", run, "--quiet"])    # finished: nothing changes
    assert (run / "policy.npz").read_bytes() == before


@pytest.mark.parametrize("args, wrong, takes", [
    (["--alpha", "0.1"], "--alpha applies to gaps, not to ppo",
     "ppo takes --memory, --tau, --gamma, --lr, --step-cost"),
    (["--algo", "gaps", "--lr", "0.1"], "--lr applies to ppo, not to gaps",
     "gaps takes --memory, --tau, --gamma, --alpha"),
    (["--algo", "gaps", "--step-cost", "0.1"], "--step-cost applies to ppo", "gaps takes"),
    (["--algo", "qlearning", "--memory", "3"], "--memory applies to ppo and gaps",
     "qlearning takes none of these flags"),
    (["--algo", "qlearning", "--gamma", "0.9"], "--gamma applies to ppo and gaps", "q_gamma"),
])
def test_flags_of_another_learner_are_refused(tmp_path, args, wrong, takes):
    run = tmp_path / "run"
    err = refused(["train", "--spec", PAPER / "spec.tltl", "--world", PAPER / "world.yaml",
                   "--episodes", "16", "--out", run, "--quiet", *args]).stderr
    assert wrong in err and takes in err, err
    assert not run.exists()


def test_train_spec_from_stdin_is_refused_with_a_right_hint(tmp_path):
    for flag, other in (("--spec", ["--world", PAPER / "world.yaml"]),
                        ("--world", ["--spec", PAPER / "spec.tltl"])):
        err = refused(["train", flag, "-", *other, "--out", tmp_path / "r", "--quiet"],
                      input="spec F do(s1)\n").stderr
        assert "not from stdin (-)" in err and f"pass {flag} FILE" in err, err
        assert "use - to read" not in err


def test_help_shows_defaults_and_describes_every_option():
    from tltlc.train_options import OPTIONS

    defaults = TrainConfig.of(spec="s", world="w").to_json()
    out = invoke(["train", "--help"], env={"COLUMNS": "200", "NO_COLOR": "1"}).stdout
    for flat, flag, _kind, shown, _help, _low, _complete in OPTIONS:
        assert shown == str(defaults[flat]), flat   # the generated table is current
        assert flag in out and f"(default: {shown})" in out, flag
    for text in ("Training episodes per seed. (default: 10000)", "(default: ppo)",
                 "(default: original+togo)", "--lr", "(default: 0.2)",
                 "(default: auto)"):
        assert text in out, out

    def walk(cmd: click.Command, path: str):
        yield path, cmd
        for name, sub in getattr(cmd, "commands", {}).items():
            yield from walk(sub, f"{path} {name}")

    undocumented = [f"{path} {p.opts[0]}" for path, cmd in walk(typer.main.get_command(app),
                                                                 "tltlc")
                    for p in cmd.params if not getattr(p, "help", None)]
    assert undocumented == []


# --------------------------------------------------------------------- the README tour

Step = tuple[str, int, list[str]]


def tour() -> list[Step]:
    """The ``$`` lines of the README's console blocks: (command, exit code, shown output)."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    steps: list[Step] = []
    for block in re.findall(r"```console\n(.*?)```", text, re.S):
        for line in block.splitlines():
            if line.startswith("$ "):
                m = re.search(r"\s+#\s*exit (\d+)\s*$", line)
                steps.append((line[2:m.start()] if m else line[2:],
                              int(m.group(1)) if m else 0, []))
            elif steps and line.strip() and block.lstrip().startswith("$"):
                steps[-1][2].append(line)
    return steps


def shown(expected: list[str], printed: str) -> None:
    """Every line of ``expected`` is printed, in order (spaces compacted; ``...``: any
    lines between; a line ending in ``...``: any end)."""
    lines = [" ".join(x.split()) for x in printed.splitlines()]
    i = 0
    for want in expected:
        want = " ".join(want.split())
        if want == "...":
            continue
        prefix = want.endswith("...")
        want = want.removesuffix("...").rstrip()
        while i < len(lines) and not (lines[i].startswith(want) if prefix else lines[i] == want):
            i += 1
        assert i < len(lines), f"not printed: {want!r}\n{printed}"
        i += 1


def test_readme_tour_runs_as_written(tmp_path):
    steps = tour()
    assert len(steps) >= 5 and steps[0][0].startswith("tltlc compile ")
    shutil.copytree(ROOT / "specs" / "paper", tmp_path / "specs" / "paper")
    bin_dir = Path(sys.executable).parent     # the venv's bin, as `. .venv/bin/activate` does
    env = dict(os.environ, PATH=f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}",
               NO_COLOR="1", COLUMNS="100", PYTHONIOENCODING="utf-8")
    assert shutil.which("tltlc", path=env["PATH"]), "tltlc is not in the venv's bin"
    for command, code, expected in steps:
        proc = subprocess.run(["bash", "-c", command], cwd=tmp_path, env=env, text=True,
                              capture_output=True, timeout=120)
        assert proc.returncode == code, (command, proc.stdout, proc.stderr)
        shown(expected, proc.stdout + proc.stderr)
