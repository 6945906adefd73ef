"""Issue 27, items 1, 2 and 5, written as the attacks (docs/security.md, "Locks", "Output
paths", "Streams"): a lock file planted as a link, a FIFO, a device or a hard link, or
naming a running pid; an output path onto a device, a FIFO or a link, empty or too long;
a closed, full or cut standard output or error; a full disk under the lock and under a
worker's hand-over file; the temporary files of a killed write. Each failed on the tree
before the issue (08e73a0)."""

from __future__ import annotations

import os
import socket
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tltlc.errors import ArtifactError
from tltlc.learn.runs import LOCK_FILE, RunLock

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "specs" / "paper"
SPEC, WORLD = str(PAPER / "spec.tltl"), str(PAPER / "world.yaml")
TINY = ["--spec", SPEC, "--world", WORLD, "--episodes", "16", "--seeds", "1"]
ROOT_ONLY = pytest.mark.skipif(os.geteuid() != 0, reason="mknod and mount need root")


def tltlc(*args: str, cwd: Path = ROOT, timeout: float = 120,
          **kw) -> subprocess.CompletedProcess:
    if "stdout" not in kw and "stderr" not in kw:
        kw.setdefault("capture_output", True)
    return subprocess.run([sys.executable, "-m", "tltlc", *args], text=True, cwd=cwd,
                          timeout=timeout, **kw)


def one_error_line(stderr: str) -> str:
    """The error line of a refusal: exactly one ``error:`` line, no traceback, no crash."""
    assert "Traceback" not in stderr and "internal error" not in stderr, stderr
    errors = [line for line in stderr.splitlines() if "error:" in line]
    assert len(errors) == 1, stderr
    return errors[0]


# ------------------------------------------------------------------------ 1. locks


def _victim_and_folder(tmp_path: Path, name: str) -> tuple[Path, Path]:
    """A file the user cares about, and an empty folder ``name`` beside it."""
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me\n")
    folder = tmp_path / name
    folder.mkdir()
    return victim, folder


def test_a_lock_planted_as_a_link_never_writes_through_it(tmp_path):
    victim, run = _victim_and_folder(tmp_path, "r")
    (run / LOCK_FILE).symlink_to(victim)
    done = tltlc("train", *TINY, "--out", str(run), "--resume", "--quiet")
    assert done.returncode == 2
    assert "symbolic link" in one_error_line(done.stderr)
    assert victim.read_text() == "keep me\n"
    assert (run / LOCK_FILE).is_symlink()


def test_a_sweeps_lock_planted_as_a_link_never_writes_through_it(tmp_path):
    """The sweep holds OUT/train.lock through the same lock: refused before any run."""
    victim, out = _victim_and_folder(tmp_path, "out")
    (out / LOCK_FILE).symlink_to(victim)
    with pytest.raises(ArtifactError, match="symbolic link"):
        RunLock(out).acquire()
    assert victim.read_text() == "keep me\n"


def test_a_lock_planted_as_a_fifo_does_not_hang(tmp_path):
    run = tmp_path / "r"
    run.mkdir()
    os.mkfifo(run / LOCK_FILE)
    code = ("import sys\nfrom tltlc.learn.runs import RunLock\nfrom tltlc.errors import "
            "ArtifactError\ntry:\n    RunLock(sys.argv[1]).acquire()\nexcept ArtifactError "
            "as e:\n    print(e.message)\n    sys.exit(2)\n")
    try:
        done = subprocess.run([sys.executable, "-c", code, str(run)], capture_output=True,
                              text=True, timeout=20)
    except subprocess.TimeoutExpired:
        pytest.fail("a FIFO planted as the lock hangs the training")
    assert done.returncode == 2 and "FIFO" in done.stdout, done
    assert stat.S_ISFIFO(os.lstat(run / LOCK_FILE).st_mode)


@ROOT_ONLY
def test_a_lock_planted_as_a_device_is_never_opened(tmp_path):
    run = tmp_path / "r"
    run.mkdir()
    os.mknod(run / LOCK_FILE, 0o666 | stat.S_IFCHR, os.makedev(1, 3))   # /dev/null's
    with pytest.raises(ArtifactError, match="character device"):
        RunLock(run).acquire()
    assert stat.S_ISCHR(os.lstat(run / LOCK_FILE).st_mode)


def test_a_lock_planted_as_a_hard_link_leaves_the_other_file_alone(tmp_path):
    victim, run = _victim_and_folder(tmp_path, "r")
    os.link(victim, run / LOCK_FILE)
    with pytest.raises(ArtifactError, match="hard link"):
        RunLock(run).acquire()
    assert victim.read_text() == "keep me\n"


def test_a_lock_naming_pid_1_is_not_taken_over(tmp_path):
    """flock is free, but the file names pid 1, which always runs: not "a training that
    ended", so nothing is taken over or written."""
    run = tmp_path / "r"
    run.mkdir()
    (run / LOCK_FILE).write_text("1\n")
    with pytest.raises(ArtifactError, match="pid 1, which is running"):
        RunLock(run).acquire()
    assert (run / LOCK_FILE).read_text() == "1\n"


def test_a_lock_naming_a_running_process_is_taken_over_only_once_it_is_gone(tmp_path):
    run = tmp_path / "r"
    run.mkdir()
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (run / LOCK_FILE).write_text(f"{child.pid}\n")
        with pytest.raises(ArtifactError, match=f"pid {child.pid}, which is running"):
            RunLock(run).acquire()
        assert (run / LOCK_FILE).read_text() == f"{child.pid}\n"
    finally:
        child.kill()
        child.wait()
    with RunLock(run) as lock:
        assert lock.took_over == child.pid


def test_a_lock_of_a_pid_that_is_gone_is_still_taken_over(tmp_path):
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    run = tmp_path / "r"
    run.mkdir()
    (run / LOCK_FILE).write_text(f"{child.pid}\n")
    with RunLock(run) as lock:
        assert lock.took_over == child.pid
        assert (run / LOCK_FILE).read_text() == f"{os.getpid()}\n"


def _tmpfs(where: Path, size: str) -> None:
    from tests.test_faults import _mount_tmpfs

    why = _mount_tmpfs(where, size)
    if why is not None:
        pytest.skip(why)


def _umount(where: Path) -> None:
    subprocess.run(["umount", str(where)], capture_output=True)


@ROOT_ONLY
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="tmpfs is Linux's")
def test_a_full_disk_under_the_lock_is_one_line_exit_2(tmp_path):
    disk = tmp_path / "disk"
    _tmpfs(disk, "64k")
    try:
        (disk / "r").mkdir()
        fd = os.open(disk / "filler", os.O_WRONLY | os.O_CREAT)   # fill it to the last block
        try:
            while os.write(fd, b"\0" * 4096):
                pass
        except OSError:
            pass
        finally:
            os.close(fd)
        done = tltlc("train", *TINY, "--out", str(disk / "r"), "--quiet")
        assert done.returncode == 2, done.stderr
        line = one_error_line(done.stderr)
        assert LOCK_FILE in line and "No space left" in line
        assert not (disk / "r" / LOCK_FILE).exists() or \
            (disk / "r" / LOCK_FILE).stat().st_size == 0
    finally:
        _umount(disk)


def test_a_full_disk_under_a_workers_hand_over_file_is_an_error(tmp_path):
    """The worker's spill file hits the file size limit (RLIMIT_FSIZE, EFBIG: what a full
    temporary folder does to it, in a process of its own): an ArtifactError that names
    the file, which is gone, never an OSError that the driver reports as a bug."""
    code = ("import resource, sys, numpy as np\n"
            "from tltlc.learn.shards import spill\nfrom tltlc.errors import ArtifactError\n"
            "resource.setrlimit(resource.RLIMIT_FSIZE, (1 << 20, 1 << 20))\n"
            "try:\n    spill({'theta': np.zeros(1 << 19)}, sys.argv[1])\n"
            "except ArtifactError as e:\n    print(e.message)\n    sys.exit(2)\n")
    path = tmp_path / "shard-0.bin"
    done = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 2, done.stderr
    assert str(path) in done.stdout and "hand its learner state over" in done.stdout
    assert not path.exists()


def test_an_error_of_a_worker_reaches_the_driver_whole(tmp_path):
    """TltlcError pickles with its hint (a worker's ArtifactError crosses a process pool:
    Exception's pickling keeps the instance's attributes)."""
    import pickle

    err = pickle.loads(pickle.dumps(ArtifactError("x: full", hint="free space")))
    assert isinstance(err, ArtifactError) and err.hint == "free space"
    assert err.render() == "error: x: full\nhint: free space"


def test_temporaries_of_a_killed_write_are_removed_on_the_next_start(tmp_path):
    """SIGKILL during the background checkpoint write leaves .checkpoint.npz.XXXXXXXX.tmp;
    the next training in that folder removes it (and nothing that is not one)."""
    run = tmp_path / "r"
    assert tltlc("train", *TINY, "--out", str(run), "--quiet").returncode == 0
    left = run / ".checkpoint.npz.k3x_9a2q.tmp"
    left.write_bytes(b"PK half a checkpoint")
    keep = [run / "notes.tmp", run / ".hidden.tmp", run / "checkpoint.npz.tmp"]
    for p in keep:
        p.write_text("mine")
    link = run / ".policy.npz.abcdefgh.tmp"
    link.symlink_to(tmp_path / "elsewhere")
    (tmp_path / "elsewhere").write_text("not tltlc's")
    done = tltlc("train", *TINY, "--out", str(run), "--resume", "--quiet")
    assert done.returncode == 0, done.stderr
    assert not left.exists()
    assert all(p.read_text() == "mine" for p in keep)
    assert link.is_symlink() and (tmp_path / "elsewhere").read_text() == "not tltlc's"


def test_abandoned_temporaries_of_a_target_go_with_its_next_write(tmp_path):
    """A compile killed mid-write leaves .fspa.json.XXXXXXXX.tmp in a folder that has no
    lock: the next write of fspa.json removes it once it is ten minutes old (a live
    writer's, younger, and other targets' stay)."""
    out = tmp_path / "c"
    out.mkdir()
    old, young = out / ".fspa.json.a1b2c3d4.tmp", out / ".fspa.json.zzzz9999.tmp"
    other = out / ".energy.json.a1b2c3d4.tmp"
    for p in (old, young, other):
        p.write_text("half")
    os.utime(old, (time.time() - 3600, time.time() - 3600))
    os.utime(other, (time.time() - 3600, time.time() - 3600))
    assert tltlc("compile", "-f", "F a", "--format", "json", "-o",
                 str(out / "fspa.json")).returncode == 0
    assert not old.exists() and young.exists() and other.exists()


# ----------------------------------------------------------------- 2. output paths


def _hoa(out: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return tltlc("compile", "-f", "F a", "--format", "hoa", "-o", out, cwd=cwd)


@ROOT_ONLY
def test_o_onto_a_device_leaves_the_device(tmp_path):
    dev = tmp_path / "null"
    os.mknod(dev, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    done = _hoa(str(dev))
    assert done.returncode == 2
    assert "character device" in one_error_line(done.stderr)
    assert stat.S_ISCHR(os.lstat(dev).st_mode)
    assert not [p for p in tmp_path.iterdir() if p.name != "null"]   # no temporary left


def test_o_onto_a_fifo_or_a_socket_leaves_it(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    done = _hoa(str(fifo))
    assert done.returncode == 2 and "FIFO" in one_error_line(done.stderr)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    sock_path = tmp_path / "sock"
    with socket.socket(socket.AF_UNIX) as sock:
        sock.bind(str(sock_path))
        done = _hoa(str(sock_path))
        assert done.returncode == 2 and "socket" in one_error_line(done.stderr)
        assert stat.S_ISSOCK(os.lstat(sock_path).st_mode)


def test_o_onto_a_link_replaces_nothing(tmp_path):
    target = tmp_path / "elsewhere.hoa"
    target.write_text("keep me\n")
    link = tmp_path / "out.hoa"
    link.symlink_to(target)
    done = _hoa(str(link))
    assert done.returncode == 2 and "symbolic link" in one_error_line(done.stderr)
    assert link.is_symlink() and target.read_text() == "keep me\n"


def test_o_empty_is_an_error_not_the_working_folder(tmp_path):
    done = _hoa("", cwd=tmp_path)
    assert done.returncode == 2 and "empty output path" in one_error_line(done.stderr)
    assert list(tmp_path.iterdir()) == []
    for args in (["train", *TINY, "--out", ""], ["render", "curves", "x", "-o", ""]):
        done = tltlc(*args, cwd=tmp_path)
        assert done.returncode == 2, (args, done.stderr)
        assert "empty output path" in one_error_line(done.stderr)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", ["a" * 300, "d/" * 2100 + "x"])
def test_o_too_long_is_one_line_exit_2(tmp_path, name):
    done = _hoa(name, cwd=tmp_path)
    assert done.returncode == 2
    assert "too long" in one_error_line(done.stderr)
    assert len(done.stderr.splitlines()[0]) < 300


# ---------------------------------------------------------------------- 5. streams

PRINTERS = [
    ["compile", "-f", "F a", "--json", "-o", "{tmp}/c"],
    ["plan", SPEC, "--world", WORLD],
    ["check", SPEC, "--world", WORLD],
    ["compile", "-f", "F a", "--format", "hoa"],
    ["--version"],
]


def _args(args: list[str], tmp: Path) -> list[str]:
    return [a.replace("{tmp}", str(tmp)) for a in args]


@pytest.mark.parametrize("args", PRINTERS, ids=lambda a: " ".join(a[:2]))
def test_a_full_stdout_is_one_line_exit_2(tmp_path, args):
    with open("/dev/full", "w") as full:
        done = tltlc(*_args(args, tmp_path), stdout=full, stderr=subprocess.PIPE)
    assert done.returncode == 2, done.stderr
    assert "<standard output>: cannot write (No space left on device)" in \
        one_error_line(done.stderr)


@pytest.mark.parametrize("args", PRINTERS[:3], ids=lambda a: " ".join(a[:2]))
def test_a_closed_stdout_is_one_line_exit_2(tmp_path, args):
    done = tltlc(*_args(args, tmp_path), stderr=subprocess.PIPE, preexec_fn=lambda: os.close(1))
    assert done.returncode == 2, done.stderr
    assert "<standard output>: cannot write" in one_error_line(done.stderr)


def test_a_closed_stdout_is_never_taken_by_an_artifact(tmp_path):
    """With descriptor 1 closed, the first file tltlc opens would get it: what is meant
    for stdout would land in the artifact. fspa.json must be the same as with a stdout."""
    ref, got = tmp_path / "ref", tmp_path / "got"
    assert tltlc("compile", "-f", "F a", "--json", "-o", str(ref)).returncode == 0
    done = tltlc("compile", "-f", "F a", "--json", "-o", str(got), stderr=subprocess.PIPE,
                 preexec_fn=lambda: os.close(1))
    assert done.returncode == 2
    for name in ("fspa.json", "energy.json", "fspa.dot"):
        assert (got / name).read_bytes() == (ref / name).read_bytes(), name


@pytest.mark.parametrize("args", PRINTERS[1:4], ids=lambda a: " ".join(a[:2]))
def test_a_reader_that_goes_away_ends_quietly(tmp_path, args):
    """`tltlc plan ... | head -0`: EPIPE on stdout is exit 141 and nothing on stderr."""
    proc = subprocess.Popen([sys.executable, "-m", "tltlc", *_args(args, tmp_path)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 141, err
    assert "Traceback" not in err and "error" not in err.lower(), err


def test_a_large_output_cut_by_head_ends_quietly(tmp_path):
    """The reader goes away in the middle of the output (`| head -c 100`)."""
    formula = " & ".join(f"F p{i}" for i in range(9))
    cmd = f"{sys.executable} -m tltlc compile -f '{formula}' --format hoa | head -c 100"
    done = subprocess.run(["bash", "-o", "pipefail", "-c", cmd], cwd=ROOT,
                          capture_output=True, timeout=120)
    assert len(done.stdout) == 100
    assert done.returncode == 141, done.stderr
    assert b"Traceback" not in done.stderr and b"error" not in done.stderr.lower()


@pytest.mark.parametrize("how", ["full", "closed"])
def test_a_full_or_closed_stderr_is_exit_2(tmp_path, how):
    """The error cannot be said where stderr is broken; the exit code says it."""
    kw: dict = {"stdout": subprocess.DEVNULL}
    if how == "closed":
        kw["preexec_fn"] = lambda: os.close(2)
        done = tltlc("compile", "-f", "F a", "-o", str(tmp_path / "c"), **kw)
    else:
        with open("/dev/full", "w") as full:
            done = tltlc("compile", "-f", "F a", "-o", str(tmp_path / "c"), stderr=full, **kw)
    assert done.returncode == 2


def test_guarded_streams_leave_a_test_runners_capture_alone(capsys):
    """In-process callers (CliRunner, pytest's capture) keep their own streams."""
    from tltlc.streams import guarded

    before = sys.stdout
    with guarded() as guard:
        assert sys.stdout is before
        print("captured")
    assert guard.exit_code(0) == 0 and capsys.readouterr().out == "captured\n"


def test_stream_failure_codes():
    from tltlc.streams import BrokenPipe, Guard, StreamError

    class Raw:
        def __init__(self, failed):
            self.failed = failed

    g = Guard()
    g.raws = [Raw(None), Raw(StreamError("standard error", "No space left on device"))]
    assert (g.exit_code(0), g.exit_code(1), g.exit_code(2), g.exit_code(70)) == (2, 2, 2, 70)
    g.raws.append(Raw(BrokenPipe("standard output")))
    assert (g.exit_code(0), g.exit_code(2), g.exit_code(70), g.exit_code(130)) == \
        (141, 141, 70, 130)
