"""Command-line habits (issue 13, item 7): the heartbeat of ``train`` when stderr is not a
terminal, the settings that differ in ``evaluate r1 r2`` and ``render curves r1 r2``, and
shell completion."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tltlc.cli import app
from tltlc.learn import TrainConfig
from tltlc.learn.reports import differing_settings, format_reports, run_settings
from tltlc.learn.runs import read_run
from tltlc.learn.train import train

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "specs" / "paper"
SPEC = str(PAPER / "spec.tltl")
WORLD = str(PAPER / "world.yaml")

BEAT = re.compile(r"^train (\d+)/(\d+) episodes \(\d+%\), [\d.]+ episodes/s, success "
                  r"[\d.]+% and trap [\d.]+% \(last 100\), elapsed \d+:\d\d:\d\d, ETA "
                  r"(\d+:\d\d:\d\d|-)$")


def invoke(args: list[str]):
    return CliRunner().invoke(app, args, prog_name="tltlc")


def test_heartbeat_when_stderr_is_a_pipe(tmp_path):
    env = dict(os.environ, TLTLC_HEARTBEAT_SECONDS="0.05")
    done = subprocess.run(
        [sys.executable, "-m", "tltlc", "train", "--spec", SPEC, "--world", WORLD,
         "--seeds", "2", "--episodes", "1600", "--out", str(tmp_path / "run")],
        capture_output=True, text=True, cwd=ROOT, env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) >= 2, lines              # at least one beat, and the last line
    assert all(BEAT.match(ln) for ln in lines), lines   # plain lines: no bar, no escapes
    counts = [int(BEAT.match(ln).group(1)) for ln in lines]   # type: ignore[union-attr]
    assert counts == sorted(counts) and counts[-1] == 1600
    assert lines[-1].startswith("train 1600/1600 episodes (100%)")
    assert len(lines[-1]) > 80                 # not cut at 80 columns
    assert "\x1b" not in done.stderr


def test_heartbeat_seconds_must_be_a_positive_number(tmp_path):
    for bad in ("x", "0", "-1", "nan"):
        done = subprocess.run(
            [sys.executable, "-m", "tltlc", "train", "--spec", SPEC, "--world", WORLD,
             "--episodes", "16", "--out", str(tmp_path / "run")],
            capture_output=True, text=True, cwd=ROOT, timeout=120,
            env=dict(os.environ, TLTLC_HEARTBEAT_SECONDS=bad))
        assert done.returncode == 2, done.stderr
        assert done.stderr.startswith(f"error: TLTLC_HEARTBEAT_SECONDS={bad!r}"), done.stderr
        assert not (tmp_path / "run").exists()   # refused before anything was written


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> tuple[Path, Path, Path]:
    """Two runs that differ in memory and seed, and a third like the first with its spec
    copied elsewhere (the same content: no difference)."""
    base = tmp_path_factory.mktemp("habits")
    r1, r2, r3 = base / "r1", base / "r2", base / "r3"
    train(TrainConfig.of(spec=SPEC, world=WORLD, seeds=2, episodes=16), r1, progress=False)
    train(TrainConfig.of(spec=SPEC, world=WORLD, seeds=2, episodes=16, memory=8, seed=5), r2,
          progress=False)
    copy = base / "elsewhere" / "spec.tltl"
    copy.parent.mkdir()
    copy.write_bytes(Path(SPEC).read_bytes())
    train(TrainConfig.of(spec=str(copy), world=WORLD, seeds=2, episodes=16), r3, progress=False)
    return r1, r2, r3


def test_settings_that_differ(runs):
    s1, s2, s3 = (run_settings(read_run(r)) for r in runs)
    assert s1["spec"].startswith("spec.tltl (") and s1["spec"] == s3["spec"]   # by hash
    assert differing_settings([s1, s2]) == ["seed", "memory"]
    assert differing_settings([s1, s3]) == []
    assert differing_settings([s1, {**s1, "spec": "spec.tltl (0123456789ab)"}]) == ["spec"]
    assert differing_settings([s1, {k: v for k, v in s1.items() if k != "order"}]) == \
        ["order"]
    report = {"run": "x", "algo": "ppo", "reward": "original", "seeds": 1,
              "episodes_trained": 8, "optimal_rate": {"value": 0, "wilson95": [0, 1]},
              "greedy_success_rate": {"value": 0}, "stochastic_success_rate": None,
              "greedy_mean_steps_success": None, "optimal_makespan": 10,
              "robustness": {"mean": 0.0, "positive": 0.0}}
    table = format_reports([report, report], ["a", "b"], settings=[s1, s2])
    assert table.splitlines()[-1] == "settings that differ: seed, memory"
    assert re.search(r"^memory \(differs\) +1 +8$", table, re.M), table
    assert format_reports([report, report], ["a", "b"], settings=[s1, s3]).endswith(
        "settings that differ: none")
    assert "differ" not in format_reports([report], ["a"])


def test_evaluate_and_render_curves_show_the_settings_that_differ(runs, tmp_path):
    r1, r2, r3 = runs
    result = invoke(["evaluate", str(r1), str(r2), "--episodes", "2"])
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert lines[-1] == "settings that differ: seed, memory", lines
    assert any(re.fullmatch(r"seed \(differs\) +0 +5", ln) for ln in lines), lines
    one = invoke(["evaluate", str(r1), "--episodes", "2"])
    assert one.exit_code == 0 and "differ" not in one.stdout
    svg = tmp_path / "c.svg"
    result = invoke(["render", "curves", str(r1), str(r2), "-o", str(svg)])
    assert result.exit_code == 0, result.output
    text = svg.read_text(encoding="utf-8")
    assert "settings that differ: seed, memory" in text
    assert "ppo, original+togo, seed=0, memory=1" in text
    assert "ppo, original+togo, seed=5, memory=8" in text
    result = invoke(["render", "curves", str(r1), str(r3), "-o", str(svg)])
    assert result.exit_code == 0, result.output
    assert "settings that differ: none" in svg.read_text(encoding="utf-8")


def test_shell_completion_is_on():
    help_text = invoke(["--help"]).stdout
    assert "--install-completion" in help_text and "--show-completion" in help_text
    env = dict(os.environ, _TLTLC_COMPLETE="complete_bash", COMP_WORDS="tltlc render cu",
               COMP_CWORD="2")
    done = subprocess.run([sys.executable, "-m", "tltlc"], capture_output=True, text=True,
                          cwd=ROOT, env=env, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["curves"]
