"""Hostile sweep files and worlds (issue 27, item 6): each test is the attack.

- A 1 kB grid of 12 lists of 10 values (10^12 configurations), or more tasks than runs
  allowed, is refused before the grid is expanded or a task's file is looked at;
  ``--max-runs`` moves the limit.
- A sweep file's spec, world and weights must be inside its folder (``/etc/passwd``,
  ``/proc/self/environ``, ``../``, a planted symbolic link are refused, and their content is
  never echoed); with ``--allow-outside`` a file outside is read only if it is named as a
  spec or a world is.
- A folder, a FIFO or a device named as a spec is called what it is, not "no such file".
- ``report.target.lower_bound: 5`` (a rate outside 0..1) is refused at its line.
- A world of 3000 agents gets the memory preflight's refusal (exit code 2), not a crash.
"""

from __future__ import annotations

import os
import resource
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tltlc.cli import app
from tltlc.learn.config import ConfigError
from tltlc.sweep.spec import load_sweep

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "specs" / "paper"
INTS = ("memory", "checkpoint_every", "ppo_epochs")
FLOATS = ("tau", "alpha", "gamma", "C", "ppo_lr", "ppo_clip", "ppo_entropy", "ppo_lambda",
          "q_alpha")


def invoke(args: list):
    return CliRunner().invoke(app, [str(a) for a in args], prog_name="tltlc")


@pytest.fixture(autouse=True)
def crash_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A crash (the bug these tests look for) writes its report under tmp_path."""
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    monkeypatch.delenv("TLTLC_DEBUG", raising=False)
    return tmp_path / "state" / "tltlc"


def sweep_text(spec: str = "spec.tltl", world: str = "world.yaml", *, tasks: int = 1,
               configs: str = "configs:\n  ppo: {}\n", extra: str = "") -> str:
    rows = "".join(f"  - {{name: t{k}, spec: {spec}, world: {world}}}\n" for k in range(tasks))
    return (f"format: tltlc.sweep\nversion: 1\ntasks:\n{rows}{configs}"
            f"seeds: {{count: 2}}\nepisodes: 16\n{extra}")


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    """A sweep's folder with a real spec and world in it."""
    d = tmp_path / "sweep"
    d.mkdir()
    shutil.copy(PAPER / "spec.tltl", d / "spec.tltl")
    shutil.copy(PAPER / "world.yaml", d / "world.yaml")
    return d


def write(folder: Path, text: str, name: str = "s.sweep.yaml") -> Path:
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path


def refused(args: list, *says: str) -> str:
    """``tltlc sweep ARGS`` is one error with exit code 2, saying each of ``says``."""
    done = invoke(["sweep", *args])
    out = done.output
    assert done.exit_code == 2, out
    assert "Traceback" not in out and len(out.strip().splitlines()) <= 2, out
    for s in says:
        assert s in out, out
    return out


# ------------------------------------------------------------------- the number of runs


def _address_space() -> None:        # the child: 1 GiB, so that building 10^12 points fails
    resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30))


def test_a_1_kb_grid_of_10_to_the_12_runs_is_refused_at_once(folder, tmp_path):
    values = {k: [str(i) if k in INTS else str(i / 20) for i in range(1, 11)]
              for k in INTS + FLOATS}
    grid = "".join(f"  {k}: [{', '.join(v)}]\n" for k, v in values.items())
    path = write(folder, sweep_text(configs=f"grid:\n{grid}"))
    assert path.stat().st_size < 1100
    env = {**os.environ, "XDG_STATE_HOME": str(tmp_path / "state"), "OPENBLAS_NUM_THREADS": "1"}
    env.pop("TLTLC_DEBUG", None)
    try:
        proc = subprocess.run([sys.executable, "-m", "tltlc", "sweep", str(path), "--out",
                               str(tmp_path / "o")], capture_output=True, text=True, cwd=ROOT,
                              env=env, timeout=20, preexec_fn=_address_space)
    except subprocess.TimeoutExpired:
        pytest.fail("the 10^12 grid was expanded (still running after 20 s)")
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith(f"{path}:5: error: grid: the sweep asks for 1000000000000 "
                                  "runs"), proc.stderr
    assert "more than the limit of 10000" in proc.stderr and "--max-runs" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_more_tasks_than_max_runs_are_refused_before_their_files(folder):
    # the tasks name a file that does not exist: they are counted, never looked at (101
    # tasks against --max-runs 100 stand for 10 001 against the default: YAML takes 6 s)
    path = write(folder, sweep_text(spec="nope.tltl", tasks=101))
    refused([path, "--max-runs", "100", "--out", folder / "o"],
            f"{path}:3: error: tasks: the sweep asks for 101 runs (101 tasks x 1 "
            "configuration), more than the limit of 100")
    with pytest.raises(ConfigError, match="no such file: nope.tltl"):
        load_sweep(path, max_runs=101)


def test_max_runs_lowers_and_raises_the_limit(folder):
    two = sweep_text(configs="configs:\n  ppo: {}\n  gaps: {algo: gaps}\n")
    path = write(folder, two)
    refused([path, "--max-runs", "1", "--out", folder / "o"],
            f"{path}:5: error: configs: the sweep asks for 2 runs (1 task x 2 "
            "configurations), more than the limit of 1")
    grid = sweep_text(configs="grid:\n  memory: [1, 2, 3]\n  tau: [0.5, 1.0]\n", tasks=2)
    path = write(folder, grid)
    with pytest.raises(ConfigError, match=r"asks for 12 runs \(2 tasks x 6 grid points\)"):
        load_sweep(path, max_runs=11)
    assert len(load_sweep(path, max_runs=12).runs()) == 12


# ------------------------------------------------------------------------- the paths


def test_files_outside_the_sweep_folder_are_refused_and_never_echoed(folder, tmp_path):
    secret = tmp_path / "secret"
    secret.mkdir()
    (secret / "key.tltl").write_text("TOPSECRET-in-a-spec-outside\n", encoding="utf-8")
    (folder / "planted.tltl").symlink_to("/etc/passwd")
    first = Path("/etc/passwd").read_text(encoding="utf-8").splitlines()[0]
    for spec, shown in (("/etc/passwd", "/etc/passwd is outside the sweep file's folder"),
                        ("../secret/key.tltl", "../secret/key.tltl is outside"),
                        ("planted.tltl", "planted.tltl is outside the sweep file's folder")):
        path = write(folder, sweep_text(spec=spec))
        out = refused([path, "--out", tmp_path / "o"], f"{path}:4: error: tasks[0].spec: {shown}",
                      "--allow-outside")
        assert first not in out and "TOPSECRET" not in out and "root:" not in out, out
    assert not (tmp_path / "o").exists()


def test_proc_self_environ_as_a_spec_echoes_no_environment(folder, tmp_path):
    """In CI the environment holds secrets: a sweep file must not print them."""
    path = write(folder, sweep_text(spec="/proc/self/environ"))
    env = {"TLTLC_TEST_SECRET": "hunter2-token-0123456789", **os.environ,
           "XDG_STATE_HOME": str(tmp_path / "state")}
    for extra in ([], ["--allow-outside"]):
        proc = subprocess.run([sys.executable, "-m", "tltlc", "sweep", str(path), "--out",
                               str(tmp_path / "o"), *extra], capture_output=True, text=True,
                              cwd=ROOT, env=env, timeout=60)
        assert proc.returncode == 2, proc.stderr
        assert "hunter2" not in proc.stderr + proc.stdout, proc.stderr
        assert f"{path}:4: error: tasks[0].spec: /proc/self/environ" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_allow_outside_reads_only_specs_and_worlds(folder, tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    shutil.copy(PAPER / "spec.tltl", elsewhere / "spec.tltl")
    path = write(folder, sweep_text(spec="../elsewhere/spec.tltl"))
    assert load_sweep(path, allow_outside=True).tasks[0].spec == str(elsewhere / "spec.tltl")
    for spec in ("/etc/passwd", "/proc/self/environ", "/dev/zero"):
        path = write(folder, sweep_text(spec=spec))
        with pytest.raises(ConfigError, match=r"is not named as a spec file is \(the name "
                                              r"ends in \.tltl\)"):
            load_sweep(path, allow_outside=True)
    path = write(folder, sweep_text(world="/etc/passwd"))
    with pytest.raises(ConfigError, match="tasks.0..world: /etc/passwd is not named as a "
                                          "world file is"):
        load_sweep(path, allow_outside=True)


def _device(path: Path) -> None:
    if os.geteuid() != 0:
        pytest.skip("creating a device node needs root")
    os.mknod(path, 0o600 | stat.S_IFCHR, os.makedev(1, 3))     # what /dev/null is


@pytest.mark.parametrize(("make", "kind"), [
    (lambda p: p.mkdir(), "a folder"),
    (lambda p: os.mkfifo(p), "a named pipe (FIFO)"),
    (_device, "a character device"),
])
def test_a_folder_a_fifo_or_a_device_is_named_as_such(folder, make, kind):
    make(folder / "odd.tltl")
    path = write(folder, sweep_text(spec="odd.tltl"))
    with pytest.raises(ConfigError) as info:
        load_sweep(path, allow_outside=False)
    text = info.value.render()
    assert f"tasks[0].spec: odd.tltl is {kind}, not a regular file" in text, text
    assert "no such file" not in text


# ------------------------------------------------------------------------- the report


@pytest.mark.parametrize(("report", "key"), [
    ("  target: {config: ppo, lower_bound: 5}\n", "report.target.lower_bound"),
    ("  target: {config: ppo, lower_bound: -0.1}\n", "report.target.lower_bound"),
    ("  reference: {name: paper, values: {ppo: 68.4}}\n", "report.reference.values.ppo"),
])
def test_a_rate_outside_0_to_1_is_refused(folder, report, key):
    path = write(folder, sweep_text(extra=f"report:\n{report}"))
    with pytest.raises(ConfigError) as info:
        load_sweep(path)
    text = info.value.render()
    assert text.startswith(f"{path}:10: error: {key}: expected a rate between 0 and 1"), text


# ----------------------------------------------------------------- the memory preflight


def _many_agents(tmp_path: Path, n: int) -> tuple[Path, Path]:
    """A spec and the paper's 5x5 grid with ``n`` agents, all at vertex 4."""
    agents = "".join(f"  r{k}: {{start: 4, services: [s1]}}\n" for k in range(n))
    world = tmp_path / "many.yaml"
    world.write_text("format: tltlc.world\nversion: 1\nname: many\ngraph:\n  grid: {rows: 5, "
                     f"cols: 5}}\nrequests:\n  s1: {{at: [21], serve: all}}\nagents:\n"
                     f"{agents}horizon: 10\n"
                     "actions: neighbors\n", encoding="utf-8")
    spec = tmp_path / "s.tltl"
    spec.write_text("spec F do(s1)\n", encoding="utf-8")
    return spec, world


def test_a_world_of_3000_agents_is_refused_by_the_preflight_not_a_crash(tmp_path, crash_dir):
    """The exact time-to-go table of 3000 agents is refused by the preflight in one line
    (its count has thousands of digits); the default recipe trains on it with the bound,
    which needs no table over position tuples (issue 24)."""
    spec, world = _many_agents(tmp_path, 3000)
    done = invoke(["train", "--spec", spec, "--world", world, "--seeds", "1", "--episodes",
                   "8", "--quiet", "--togo", "exact", "--out", tmp_path / "run"])
    out = done.output
    assert done.exit_code == 2, out
    assert out.startswith("error: world: the training needs about 1 EiB or more of memory"), out
    assert "~10^4193 position tuples" in out and len(out) < 1000, out
    assert not crash_dir.exists() and not (tmp_path / "run").exists()
    done = invoke(["train", "--spec", spec, "--world", world, "--seeds", "1", "--episodes",
                   "8", "--quiet", "--out", tmp_path / "run"])
    assert done.exit_code == 0, done.output
    assert '"togo": "bound"' in (tmp_path / "run" / "config.json").read_text()
    assert not crash_dir.exists()


@pytest.mark.parametrize("command", ["plan", "check"])
def test_a_world_of_5000_agents_is_refused_by_the_planner_not_a_crash(tmp_path, crash_dir,
                                                                      command):
    """The position tuples of 5000 agents have more than 4300 digits, which ``str`` refuses:
    the planner's count stops at its bound and the message gives an order of magnitude."""
    spec, world = _many_agents(tmp_path, 5000)
    done = invoke([command, spec, "--world", world])
    if command == "check":   # (check runs what fits and says which checks it skipped)
        assert done.exit_code in (0, 1), done.output
        assert "were skipped" in done.output and "~10^" in done.output, done.output
    else:
        assert done.exit_code == 2, done.output
        assert "position tuples are too many to index" in done.output and \
            len(done.output) < 1000, done.output
    assert not crash_dir.exists()
