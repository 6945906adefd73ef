"""Crash reports against other local users (issue 27, item 7): each test is the attack.

- Another user reads ``~/.local/state/tltlc/crash-*.txt`` (it names the command line): the
  report is 0600 in a 0700 folder, and an existing 0755 folder is tightened.
- A relative ``XDG_STATE_HOME`` would put the report in whatever folder tltlc runs in.
- Another user creates the report's folder first, or plants a symbolic link there, in the
  shared temporary folder or in ``$XDG_STATE_HOME``: nothing is written through it.
- A 100 kB command line is not copied whole into the one line or the report.
- ``TLTLC_DEBUG=off`` does not turn tracebacks on.
"""

from __future__ import annotations

import os
import pwd
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tltlc.cli import app
from tltlc.crash import report_crash

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "specs" / "paper"
PLAN_ARGS = ["plan", str(PAPER / "spec.tltl"), "--world", str(PAPER / "world.yaml")]


def _boom(*args, **kwargs):
    raise RuntimeError("simulated bug")


@pytest.fixture(autouse=True)
def crashing(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Iterator[None]:
    """`tltlc plan` crashes; the default umask; HOME and the temporary folder in tmp_path."""
    monkeypatch.setattr("tltlc.product.plan.plan", _boom)
    monkeypatch.delenv("TLTLC_DEBUG", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    shared = tmp_path / "shared-tmp"
    shared.mkdir()
    shared.chmod(0o1777)
    monkeypatch.setattr(tempfile, "tempdir", str(shared))
    old = os.umask(0o022)
    yield
    os.umask(old)


def crash(*args: str):
    result = CliRunner().invoke(app, [*args, *PLAN_ARGS], prog_name="tltlc")
    assert result.exit_code == 70, result.output
    assert len(result.stderr.splitlines()) == 1 or "Traceback" in result.stderr, result.stderr
    return result


def report_of(result) -> Path | None:
    line = result.stderr.splitlines()[-1]
    if "no crash report could be written" in line:
        return None
    return Path(line.split("with the crash report ", 1)[1].split(";", 1)[0])


def mode(path: Path) -> int:
    return stat.S_IMODE(os.lstat(path).st_mode)


def nobody() -> tuple[int, int]:
    if os.geteuid() != 0:
        pytest.skip("making a folder of another user needs root")
    try:
        pw = pwd.getpwnam("nobody")
    except KeyError:
        pytest.skip("no user nobody")
    return pw.pw_uid, pw.pw_gid


def test_the_report_is_0600_in_a_0700_folder(tmp_path, monkeypatch):
    state = tmp_path / "state"
    monkeypatch.setenv("XDG_STATE_HOME", str(state))
    report = report_of(crash())
    assert report is not None and report.parent == state / "tltlc"
    assert mode(report) == 0o600 and mode(report.parent) == 0o700
    report.unlink()
    report.parent.chmod(0o755)               # a folder an earlier tltlc left readable
    report = report_of(crash())
    assert report is not None and mode(report.parent) == 0o700 and mode(report) == 0o600


def test_a_relative_xdg_state_home_is_ignored(tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setenv("XDG_STATE_HOME", "state")
    report = report_of(crash())
    assert not (work / "state").exists()
    assert report is not None and report.parent == tmp_path / "home" / ".local" / "state" / "tltlc"


@pytest.mark.parametrize("plant", ["link", "other user"])
def test_a_planted_shared_temp_folder_gets_no_report(tmp_path, monkeypatch, plant):
    blocked = tmp_path / "not-a-folder"
    blocked.write_text("")
    monkeypatch.setenv("XDG_STATE_HOME", str(blocked))      # the state folder cannot be made
    monkeypatch.setenv("HOME", str(blocked))
    attacker = tmp_path / "attacker"
    attacker.mkdir()
    attacker.chmod(0o777)
    planted = tmp_path / "shared-tmp" / "tltlc-crashes"
    if plant == "link":
        planted.symlink_to(attacker)
    else:
        planted.mkdir()
        planted.chmod(0o777)
        os.chown(planted, *nobody())
    report = report_of(crash())
    assert list(attacker.iterdir()) == []
    if planted.is_dir() and not planted.is_symlink():
        assert list(planted.iterdir()) == []
    assert report is None or (report.parent.stat().st_uid == os.geteuid()
                              and mode(report.parent) == 0o700)


@pytest.mark.parametrize("plant", ["link", "other user"])
def test_a_planted_state_folder_gets_no_report(tmp_path, monkeypatch, plant):
    state = tmp_path / "state"
    state.mkdir()
    monkeypatch.setenv("XDG_STATE_HOME", str(state))
    attacker = tmp_path / "attacker"
    attacker.mkdir()
    attacker.chmod(0o777)
    if plant == "link":
        (state / "tltlc").symlink_to(attacker)
    else:
        attacker = state / "tltlc"
        attacker.mkdir()
        attacker.chmod(0o777)
        os.chown(attacker, *nobody())
    result = crash()
    assert list(attacker.iterdir()) == []
    assert "no crash report could be written" in result.stderr


def test_a_100_kb_command_line_is_cut(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    formula = " & ".join(f"F at(r1, {k % 25})" for k in range(8000))
    assert len(formula) > 100_000
    assert report_crash(RuntimeError("simulated bug"), ["compile", "-f", formula]) == 70
    line = capsys.readouterr().err
    assert len(line.splitlines()) == 1 and len(line) < 1000, len(line)
    assert "characters)" in line
    report = next((tmp_path / "state" / "tltlc").iterdir())
    command = [ln for ln in report.read_text(encoding="utf-8").splitlines()
               if ln.startswith("command: ")]
    assert len(command) == 1 and len(command[0]) < 2100, len(command[0])
    assert report.stat().st_size < 20_000


@pytest.mark.parametrize(("value", "on"), [
    ("off", False), ("0", False), ("no", False), ("false", False), ("", False),
    ("nope", False), ("1", True), ("true", True), ("YES", True), (" True ", True),
])
def test_tltlc_debug_is_on_only_for_1_true_yes(tmp_path, monkeypatch, value, on):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    monkeypatch.setenv("TLTLC_DEBUG", value)
    result = crash()
    assert ("Traceback (most recent call last)" in result.stderr) is on, result.stderr
