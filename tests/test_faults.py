"""Faults from outside (issue 13, acceptance 2): a disk that fills up while a checkpoint is
written, and a training killed with SIGKILL, then resumed. Real processes, real files.

- Disk full (root only, on a tiny tmpfs): ``tltlc train`` exits 2 with one line that names
  the file and says "No space left", no traceback; config.json and the last checkpoint
  are intact, no temporary file or lock is left behind; with room again, ``--resume``
  finishes the run to the same bytes as an uninterrupted one.
- SIGKILL after the first checkpoint: ``--resume`` takes the stale lock over and finishes
  the run to the same bytes as an uninterrupted one.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tltlc.learn import TrainConfig
from tltlc.learn.runs import LOCK_FILE, read_checkpoint
from tltlc.learn.train import FINISHED_FILES, train

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "specs" / "paper"
SPEC = str(PAPER / "spec.tltl")
WORLD = str(PAPER / "world.yaml")


def tltlc(*args: str, timeout: float = 120, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tltlc", *args], capture_output=True,
                          text=True, cwd=ROOT, timeout=timeout, **kw)


def write_config(path: Path, **settings) -> Path:
    lines = [f"spec: {SPEC}", f"world: {WORLD}"] + [f"{k}: {v}" for k, v in settings.items()]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def same_files(run: Path, ref: Path) -> None:
    for name in FINISHED_FILES:
        assert (run / name).read_bytes() == (ref / name).read_bytes(), name


# ------------------------------------------------------------------ disk full (tmpfs)


def _mount_tmpfs(where: Path, size: str) -> str | None:
    """Mount a tmpfs of ``size`` at ``where``; None, or why it cannot be done."""
    if not sys.platform.startswith("linux"):
        return "tmpfs is Linux's"
    if os.geteuid() != 0:
        return "mounting a tmpfs needs root"
    if shutil.which("mount") is None or shutil.which("umount") is None:
        return "no mount/umount command"
    where.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        return f"mount -t tmpfs failed: {done.stderr.strip() or done.returncode}"
    return None


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="tmpfs is Linux's")
def test_disk_full_while_writing_a_checkpoint(tmp_path):
    """A tmpfs of 1.5 checkpoints holds config.json and the first checkpoint (two seeds;
    its size measured on a run of 200 episodes); writing the second one (through a
    temporary file next to the first) fills it."""
    probe = tmp_path / "probe"
    train(TrainConfig.of(spec=SPEC, world=WORLD, seeds=2, episodes=200, checkpoint_every=200),
          probe, progress=False)
    size = (probe / "checkpoint.npz").stat().st_size
    disk = tmp_path / "disk"
    why = _mount_tmpfs(disk, f"{(3 * size // 2 + (64 << 10)) >> 10}k")
    if why is not None:
        pytest.skip(why)
    try:
        cfg = write_config(tmp_path / "train.yaml", seeds=2, episodes=1000,
                           checkpoint_every=200)
        run = disk / "run"
        result = tltlc("train", "--config", str(cfg), "--out", str(run), "--quiet")
        assert result.returncode == 2, result.stderr
        assert "Traceback" not in result.stderr
        lines = result.stderr.splitlines()
        assert len(lines) == 2 and lines[1].startswith("hint: free space"), lines
        assert lines[0].startswith(f"error: {run / 'checkpoint.npz'}: cannot write"), lines
        assert "No space left" in lines[0], lines
        assert result.stdout == ""
        # what was written before the disk filled up is intact
        assert sorted(p.name for p in run.iterdir()) == \
            ["checkpoint.npz", "config.json", "metrics.csv"]   # no .tmp, no lock
        config_bytes = (run / "config.json").read_bytes()
        assert read_checkpoint(run / "checkpoint.npz").episode == 200
        # with room again, the run resumes to the result of an uninterrupted run
        grow = subprocess.run(["mount", "-o", f"remount,size={(8 * size >> 20) + 8}m",
                               str(disk)],
                              capture_output=True, text=True)
        assert grow.returncode == 0, grow.stderr
        resumed = tltlc("train", "--out", str(run), "--resume", "--quiet")
        assert resumed.returncode == 0, resumed.stderr
        assert (run / "config.json").read_bytes() == config_bytes
        ref = tmp_path / "elsewhere" / "ref"     # the same depth: the same config.json
        train(TrainConfig.of(spec=SPEC, world=WORLD, seeds=2, episodes=1000,
                          checkpoint_every=200), ref, progress=False)
        same_files(run, ref)
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)


# ----------------------------------------------------------------- SIGKILL and resume


@pytest.mark.skipif(sys.platform == "win32", reason="SIGKILL is POSIX")
def test_sigkill_during_train_then_resume(tmp_path):
    episodes, every = 4000, 200
    cfg = write_config(tmp_path / "train.yaml", seeds=2, episodes=episodes,
                       checkpoint_every=every)
    run = tmp_path / "a" / "run"
    proc = subprocess.Popen([sys.executable, "-m", "tltlc", "train", "--config", str(cfg),
                             "--out", str(run), "--quiet"], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        end = time.monotonic() + 60
        while not (run / "checkpoint.npz").exists():
            assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
            assert time.monotonic() < end, "no checkpoint within 60 s"
            time.sleep(0.01)
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait(timeout=30) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    killed_at = read_checkpoint(run / "checkpoint.npz").episode
    assert 0 < killed_at < episodes and killed_at % every == 0
    assert not (run / "policy.npz").exists()
    assert (run / LOCK_FILE).read_text().strip() == str(proc.pid)   # left by the killed one
    resumed = tltlc("train", "--out", str(run), "--resume", "--quiet")
    assert resumed.returncode == 0, resumed.stderr
    assert "Traceback" not in resumed.stderr
    assert f"took over the lock of pid {proc.pid}" in resumed.stderr
    assert not (run / LOCK_FILE).exists()
    ref = tmp_path / "b" / "ref"
    train(TrainConfig.of(spec=SPEC, world=WORLD, seeds=2, episodes=episodes,
                      checkpoint_every=every), ref, progress=False)
    same_files(run, ref)
