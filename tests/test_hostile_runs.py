"""Hostile use of the command line (issue 13, items 3-5): degenerate tasks, run folders
shared or resumed, killed trainings, and the last resort for unexpected exceptions.

- Degenerate tasks (``true``, ``false``, a first state that is final or the trap) get one
  clear answer from plan, check and train, and no traceback.
- A run folder is written by one training at a time (``RUN/train.lock``); a stale lock is
  taken over; resuming a finished run leaves every file byte-identical; a training whose
  end fails after its policy has been trained keeps policy.npz; a SIGKILLed
  ``train --workers 2`` leaves no worker process behind.
- An unexpected exception prints one line, writes a crash report and exits 70; ``--debug``
  and ``TLTLC_DEBUG=1`` show the traceback.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tltlc import __version__
from tltlc.cli import app
from tltlc.errors import PlanError, TltlcError
from tltlc.learn import TrainConfig
from tltlc.learn.runs import LOCK_FILE, RunLock
from tltlc.learn.train import train

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "specs" / "paper"
WORLD = str(PAPER / "world.yaml")
SPEC = str(PAPER / "spec.tltl")

# one-line specs decided before any step in the paper world (r1 starts on vertex 4)
DEGENERATE = {
    "true": "spec true\n",                       # valid: the initial state is final
    "false": "spec false\n",                     # unsatisfiable: the initial state is the trap
    "trap": "spec !at(r1, 4) U do(s1)\n",        # x_0 drives the automaton into the trap
    "sat": "spec F at(r1, 4)\n",                 # x_0 drives the automaton into a final state
}


def invoke(args: list[str], **kw):
    return CliRunner().invoke(app, args, prog_name="tltlc", **kw)


def no_traceback(result) -> None:
    assert "Traceback" not in result.stdout + result.stderr, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), \
        result.exception


@pytest.fixture
def specs(tmp_path: Path) -> dict[str, str]:
    out = {}
    for name, text in DEGENERATE.items():
        path = tmp_path / f"{name}.tltl"
        path.write_text(text, encoding="utf-8")
        out[name] = str(path)
    return out


@pytest.fixture(autouse=True)
def crash_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Crash reports of this module go to a temporary $XDG_STATE_HOME."""
    state = tmp_path / "state"
    monkeypatch.setenv("XDG_STATE_HOME", str(state))
    monkeypatch.delenv("TLTLC_DEBUG", raising=False)
    return state / "tltlc"


# --------------------------------------------------------------------- degenerate tasks


@pytest.mark.parametrize("name", ["true", "sat"])
def test_plan_already_satisfied(specs, name):
    result = invoke(["plan", specs[name], "--world", WORLD])
    no_traceback(result)
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert len(lines) == 1 and lines[0].startswith("already satisfied in world "), lines
    assert "makespan 0" in lines[0]
    plan = json.loads(invoke(["plan", specs[name], "--world", WORLD, "--json"]).stdout)
    assert plan["realizable"] and plan["makespan"] == 0


@pytest.mark.parametrize("name, says", [
    ("false", "the task is unsatisfiable: no trace reaches a final state"),
    ("trap", "not realizable in world 'paper-example': the first state x_0"),
])
def test_plan_unsatisfiable_or_trapped(specs, name, says):
    result = invoke(["plan", specs[name], "--world", WORLD])
    no_traceback(result)
    assert result.exit_code == 1, result.output   # documented: 1 when not realizable
    lines = result.stdout.splitlines()
    assert len(lines) == 1 and lines[0].startswith(says), lines
    plan = json.loads(invoke(["plan", specs[name], "--world", WORLD, "--json"]).stdout)
    assert not plan["realizable"] and plan["reason"]


@pytest.mark.parametrize("name, code, exit_code, strict_exit", [
    ("true", "valid", 0, 1),
    ("sat", "satisfied-at-start", 0, 1),
    ("false", "unsatisfiable", 1, 1),
    ("trap", "unrealizable", 1, 1),
])
def test_check_degenerate(specs, name, code, exit_code, strict_exit):
    result = invoke(["check", specs[name], "--world", WORLD, "--json"])
    no_traceback(result)
    assert result.exit_code == exit_code, result.output
    report = json.loads(result.stdout)
    assert code in {f["code"] for f in report["findings"]}, report
    assert invoke(["check", specs[name], "--world", WORLD, "--strict"]).exit_code == strict_exit


@pytest.mark.parametrize("name, says", [
    ("true", "the task is already satisfied in world 'paper-example'"),
    ("sat", "the task is already satisfied in world 'paper-example'"),
    ("false", "the task is unsatisfiable"),
    ("trap", "the task is unrealizable in world 'paper-example'"),
])
def test_train_refuses_degenerate(specs, tmp_path, name, says):
    run = tmp_path / f"run-{name}"
    result = invoke(["train", "--spec", specs[name], "--world", WORLD, "--episodes", "8",
                     "--out", str(run), "--quiet"])
    no_traceback(result)
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert lines[0].startswith(f"error: {specs[name]}: nothing to train: {says}"), lines
    assert all(ln.startswith("hint: ") for ln in lines[1:]) and len(lines) == 2, lines
    assert not run.exists()   # refused before anything was written


@pytest.mark.parametrize("name", ["true", "false"])
def test_compile_with_world_degenerate(specs, tmp_path, name):
    """`compile --world` of `true` and `false` no longer crashes in the world search."""
    out = tmp_path / f"c-{name}"
    result = invoke(["compile", specs[name], "--world", WORLD, "-o", str(out)])
    no_traceback(result)
    assert result.exit_code == 0, result.output
    assert (out / "energy.world.json").exists()


def test_huge_seed_is_a_config_error(tmp_path):
    run = tmp_path / "run"
    result = invoke(["train", "--spec", SPEC, "--world", WORLD, "--episodes", "8",
                     "--seed", str(2**63 - 1), "--seeds", "2", "--out", str(run), "--quiet"])
    no_traceback(result)
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith("error: seed: the last seed"), result.stderr
    assert f"at most {2**63 - 2} for 2 seeds" in result.stderr
    assert not run.exists()
    # the largest seeds that fit train and are written
    result = invoke(["train", "--spec", SPEC, "--world", WORLD, "--episodes", "8",
                     "--seed", str(2**63 - 2), "--seeds", "2", "--out", str(run), "--quiet"])
    assert result.exit_code == 0, result.output
    assert (run / "policy.npz").exists()


# ------------------------------------------------------------------------ run folders


def small(tmp_path: Path, **kw) -> TrainConfig:
    return TrainConfig.of(spec=SPEC, world=WORLD, seeds=2, episodes=16, **kw)


def snapshot(run: Path) -> dict[str, tuple[bytes, int]]:
    return {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in sorted(run.iterdir())}


def train_args(run: Path, *extra: str) -> list[str]:
    return ["train", "--spec", SPEC, "--world", WORLD, "--seeds", "2", "--episodes", "16",
            "--out", str(run), "--quiet", *extra]


def test_second_training_into_a_locked_folder_refuses(tmp_path):
    run = tmp_path / "run"
    with RunLock(run):
        assert (run / LOCK_FILE).read_text().strip() == str(os.getpid())
        for extra in ([], ["--resume"]):
            result = invoke(train_args(run, *extra))
            no_traceback(result)
            assert result.exit_code == 2, result.output
            assert f"another training (pid {os.getpid()}) is writing this run folder" \
                in result.stderr.splitlines()[0], result.stderr
        assert sorted(p.name for p in run.iterdir()) == [LOCK_FILE]   # nothing written
    assert not run.exists() or not (run / LOCK_FILE).exists()
    result = invoke(train_args(run))
    assert result.exit_code == 0, result.output
    assert not (run / LOCK_FILE).exists()      # released at the end


def test_stale_lock_is_taken_over(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / LOCK_FILE).write_text("4194303\n")   # nobody holds it: its holder ended
    result = invoke(train_args(run))
    assert result.exit_code == 0, result.output
    assert "took over the lock of pid 4194303, which no longer runs" in result.stderr
    assert json.loads(result.stdout)["warnings"][0].endswith(
        "(a training that ended without releasing it)")
    assert not (run / LOCK_FILE).exists()


def test_resume_of_a_finished_run_changes_nothing(tmp_path):
    run = tmp_path / "run"
    assert invoke(train_args(run)).exit_code == 0
    before = snapshot(run)
    assert set(before) == {"config.json", "policy.npz", "curves.npz", "checkpoint.npz",
                           "metrics.csv"}
    for args in (["train", "--out", str(run), "--resume", "--quiet"],
                 train_args(run, "--resume"), train_args(run, "--resume", "--workers", "2")):
        result = invoke(args)
        no_traceback(result)
        assert result.exit_code == 0, result.output
        assert result.stderr.strip() == (f"{run}: the run is already finished (16 of 16 "
                                          "episodes); nothing was changed"), result.stderr
        summary = json.loads(result.stdout)
        assert summary["already_finished"] is True and summary["episodes"] == 16
        assert snapshot(run) == before         # the same bytes, not even rewritten


def test_policy_is_written_before_the_end_can_fail(tmp_path, monkeypatch):
    """A failure after the training (here: the energy table of the diagnostics) keeps the
    trained policy; a resume then writes the missing files, and the run equals an
    uninterrupted one, bit for bit."""
    import tltlc.learn.train as train_mod

    ref = tmp_path / "ref"
    train(small(tmp_path), ref, progress=False)
    run = tmp_path / "run"
    real = train_mod.state_info

    def failing(game):
        raise PlanError("the world search explored too much (simulated)")

    monkeypatch.setattr(train_mod, "state_info", failing)
    with pytest.raises(TltlcError, match="simulated"):
        train(small(tmp_path), run, progress=False)
    assert (run / "policy.npz").read_bytes() == (ref / "policy.npz").read_bytes()
    assert (run / "checkpoint.npz").read_bytes() == (ref / "checkpoint.npz").read_bytes()
    assert not (run / "curves.npz").exists() and not (run / LOCK_FILE).exists()
    monkeypatch.setattr(train_mod, "state_info", real)
    res = train(small(tmp_path), run, resume=True, progress=False)
    assert res.already_finished and res.completed == ("curves.npz", "metrics.csv")
    assert "wrote its missing curves.npz, metrics.csv" in (res.note or "")
    for name in ("config.json", "policy.npz", "curves.npz", "checkpoint.npz", "metrics.csv"):
        assert (run / name).read_bytes() == (ref / name).read_bytes(), name


# ------------------------------------------------------- real processes: lock and SIGKILL


def _proc_table() -> dict[int, tuple[int, int, str]]:
    """pid -> (ppid, session id, state) of every process (Linux /proc)."""
    out = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        out[int(entry)] = (int(fields[1]), int(fields[3]), fields[0])
    return out


def _wait_for(cond, timeout: float, what: str):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        got = cond()
        if got:
            return got
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_two_processes_and_sigkill_of_a_worker_pool(tmp_path):
    """A `train --workers 2` runs; a second `train` into its folder refuses with its pid;
    SIGKILL of the first leaves no worker behind; the next training takes the lock over."""
    run = tmp_path / "run"
    args = [sys.executable, "-m", "tltlc", "train", "--spec", SPEC, "--world", WORLD,
            "--seeds", "2", "--workers", "2", "--episodes", "1000000", "--out", str(run),
            "--quiet"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True, cwd=ROOT)
    try:
        def workers():
            if proc.poll() is not None:
                raise AssertionError(proc.stderr.read().decode() if proc.stderr else "")
            kids = [p for p, (pp, _, st) in _proc_table().items()
                    if pp == proc.pid and st != "Z"]
            return kids if len(kids) >= 2 else None

        kids = _wait_for(workers, 120, "two worker processes")
        assert (run / LOCK_FILE).read_text().strip() == str(proc.pid)
        second = subprocess.run([sys.executable, "-m", "tltlc", *train_args(run)],
                                capture_output=True, text=True, cwd=ROOT, timeout=120)
        assert second.returncode == 2, second.stderr
        assert "Traceback" not in second.stderr
        assert f"another training (pid {proc.pid}) is writing this run folder" in second.stderr
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)

        def gone():
            table = _proc_table()
            left = [p for p, (_, sid, st) in table.items() if sid == proc.pid and st != "Z"]
            return not left and not any(k in table and table[k][2] != "Z" for k in kids)

        _wait_for(gone, 10, f"the workers {kids} of the killed training to end")
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    # the lock file of the killed training is left behind, and taken over
    assert (run / LOCK_FILE).read_text().strip() == str(proc.pid)
    result = invoke(train_args(run))
    assert result.exit_code == 0, result.output
    assert f"took over the lock of pid {proc.pid}" in result.stderr


# --------------------------------------------------------------------- the last resort


def _boom(*args, **kwargs):
    raise RuntimeError("simulated bug\nwith a second line")


PLAN_ARGS = ["plan", SPEC, "--world", WORLD]


def test_unexpected_exception_is_one_line_a_report_and_70(monkeypatch, crash_dir):
    monkeypatch.setattr("tltlc.product.plan.plan", _boom)
    result = invoke(PLAN_ARGS)
    assert result.exit_code == 70, result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and "Traceback" not in result.output, result.stderr
    line = lines[0]
    assert line.startswith("tltlc: internal error (RuntimeError: simulated bug with a second "
                           "line) in `tltlc plan "), line
    assert f"tltlc {__version__}" in line and "please report it" in line
    assert "--debug or TLTLC_DEBUG=1 shows the traceback" in line
    m = re.search(r"with the crash report (\S+);", line)
    assert m, line
    report = Path(m.group(1))
    assert report.parent == crash_dir and re.fullmatch(r"crash-\d{8}T\d{6}-\d+(-\d+)?\.txt",
                                                       report.name)
    text = report.read_text(encoding="utf-8")
    assert f"tltlc {__version__} crash report" in text
    assert "command: tltlc plan " in text
    assert "Traceback (most recent call last)" in text and "RuntimeError: simulated bug" in text


@pytest.mark.parametrize("how", ["flag", "env"])
def test_debug_shows_the_traceback(monkeypatch, how):
    monkeypatch.setattr("tltlc.product.plan.plan", _boom)
    if how == "env":
        monkeypatch.setenv("TLTLC_DEBUG", "1")
        result = invoke(PLAN_ARGS)
    else:
        result = invoke(["--debug", *PLAN_ARGS])
    assert result.exit_code == 70, result.output
    assert "Traceback (most recent call last)" in result.stderr
    assert "RuntimeError: simulated bug" in result.stderr
    assert result.stderr.splitlines()[-1].startswith("tltlc: internal error (RuntimeError")


def test_no_writable_crash_folder_still_one_line(monkeypatch, tmp_path):
    import tltlc.crash as crash

    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setattr(crash, "crash_dirs", lambda: [blocker / "a", blocker / "b"])
    monkeypatch.setattr("tltlc.product.plan.plan", _boom)
    result = invoke(PLAN_ARGS)
    assert result.exit_code == 70
    assert "no crash report could be written" in result.stderr
    assert len(result.stderr.splitlines()) == 1


def test_ctrl_c_stray_errors_and_closed_pipes_are_not_crashes(monkeypatch, crash_dir):
    def interrupt(*a, **k):
        raise KeyboardInterrupt

    def stray(*a, **k):
        raise TltlcError("a library error no command caught", hint="a hint")

    def pipe(*a, **k):
        raise BrokenPipeError(32, "Broken pipe")

    for fn, code in ((interrupt, 130), (stray, 2), (pipe, 1)):
        monkeypatch.setattr("tltlc.product.plan.plan", fn)
        result = invoke(PLAN_ARGS)
        assert result.exit_code == code, (fn, result.output)
        assert "internal error" not in result.stderr and "Traceback" not in result.output
    assert result.stderr == ""
    monkeypatch.setattr("tltlc.product.plan.plan", stray)
    assert invoke(PLAN_ARGS).stderr == "error: a library error no command caught\nhint: a hint\n"
    assert not crash_dir.exists()


def test_the_installed_entry_point_reports_too(tmp_path):
    """The real entry (`python -m tltlc`, as the console script calls the app) prints the
    one line and exits 70; no traceback reaches the terminal."""
    code = ("import runpy, sys, tltlc.product.plan as p\n"
            "def boom(*a, **k): raise ZeroDivisionError('simulated')\n"
            "p.plan = boom\n"
            "sys.argv = ['tltlc', *sys.argv[1:]]\n"
            "runpy.run_module('tltlc', run_name='__main__')\n")
    env = {**os.environ, "XDG_STATE_HOME": str(tmp_path / "state")}
    env.pop("TLTLC_DEBUG", None)
    proc = subprocess.run([sys.executable, "-c", code, *PLAN_ARGS], capture_output=True,
                          text=True, cwd=ROOT, env=env, timeout=120)
    assert proc.returncode == 70, proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.splitlines()) == 1
    assert "internal error (ZeroDivisionError: simulated)" in proc.stderr
    assert len(list((tmp_path / "state" / "tltlc").iterdir())) == 1
