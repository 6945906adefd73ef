"""The Ray workers' input cache (tltlc/learn/inputs.py; docs/security.md, "The input
cache"), attacked the way another local user would: each test plants something where the
cache was (``$TMPDIR/tltlc-inputs-<uid>``, a predictable name in a shared folder) and, where
it makes sense, where it is now (``$XDG_CACHE_HOME/tltlc/inputs``), and checks that tltlc
never writes into, waits on, or hands a worker anything but the driver's bytes."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import stat
import subprocess
import sys
import tempfile
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import tltlc.learn.shards as shards
from tltlc.errors import ArtifactError
from tltlc.learn import inputs
from tltlc.learn.config import TrainConfig
from tltlc.learn.inputs import resolved, with_inputs
from tltlc.learn.shards import ShardState, run_unit

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "specs" / "paper"
NOBODY = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups"]


@dataclass
class Box:
    """One test's world: a shared temporary folder (sticky, like /tmp), a private cache."""

    shared: Path          # $TMPDIR
    old: Path             # the old predictable cache: $TMPDIR/tltlc-inputs-<uid>
    cache: Path           # the cache now: $XDG_CACHE_HOME/tltlc/inputs
    plain: dict           # settings whose files are on this machine
    world: bytes          # the world file's bytes
    sha: str              # and their sha256

    def wire(self) -> dict:
        return with_inputs(self.plain)


@pytest.fixture
def box(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Box]:
    # a folder every user can reach (tmp_path is private): another user plants here
    shared = Path(tempfile.mkdtemp(prefix="tltlc-shared-", dir="/tmp"))
    shared.chmod(0o1777)
    monkeypatch.setenv("TMPDIR", str(shared))
    monkeypatch.setattr(tempfile, "tempdir", str(shared))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    (tmp_path / "home").mkdir()
    (tmp_path / "xdg").mkdir(mode=0o700)
    (tmp_path / "xdg").chmod(0o700)   # whatever the umask: a folder of yours alone
    if hasattr(inputs, "_fallback"):
        monkeypatch.setattr(inputs, "_fallback", None)
    driver = tmp_path / "driver"
    driver.mkdir()
    for name in ("spec.tltl", "world.yaml"):
        shutil.copy(PAPER / name, driver / name)
    plain = TrainConfig.of(spec=str(driver / "spec.tltl"), world=str(driver / "world.yaml"),
                        seeds=2, episodes=8).to_json()
    world = (driver / "world.yaml").read_bytes()
    try:
        yield Box(shared, shared / f"tltlc-inputs-{os.getuid()}", tmp_path / "xdg" / "tltlc"
                  / "inputs", plain, world, hashlib.sha256(world).hexdigest())
    finally:
        shutil.rmtree(shared, ignore_errors=True)


def evil_world(box: Box) -> bytes:
    """A valid world of the attacker's: robot 1 starts elsewhere."""
    evil = box.world.replace(b"r1: {start: 4,", b"r1: {start: 0,")
    assert evil != box.world
    return evil


def under_xdg(box: Box, rel: str) -> Path:
    """``$XDG_CACHE_HOME/rel`` (``SHA``: the world's sha256), each folder made 0700 as
    tltlc makes them, whatever the umask."""
    folder = box.cache.parent.parent
    for part in rel.replace("SHA", box.sha).split("/"):
        folder = folder / part
        folder.mkdir(exist_ok=True)
        folder.chmod(0o700)
    return folder


def private_levels(box: Box, *levels: str) -> Path:
    """The cache's folders as tltlc makes them, down to ``levels`` below it."""
    return under_xdg(box, "/".join(["tltlc", "inputs", *levels]))


def assert_driver_bytes(box: Box, local: dict) -> None:
    for key in ("spec", "world"):
        path = Path(local[key])
        assert not path.is_symlink() and path.is_file()
        assert path.read_bytes() == Path(box.plain[key]).read_bytes()
        assert path.name == Path(box.plain[key]).name
        assert not path.is_relative_to(box.shared), f"{path} is in the shared folder"


def needs_other_user() -> None:
    if os.geteuid() != 0 or shutil.which("setpriv") is None:
        pytest.skip("acting as another user needs root and setpriv (util-linux)")


def as_nobody(*cmd: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run([*NOBODY, *cmd], check=check, capture_output=True, timeout=30)


# --- the old predictable name in the shared folder: never used ----------------------

def test_a_file_planted_at_the_shared_name_changes_nothing(box: Box):
    box.old.write_bytes(b"planted")
    local = resolved(box.wire())
    assert_driver_bytes(box, local)
    assert box.old.read_bytes() == b"planted"


def test_a_world_writable_folder_at_the_shared_name_gets_nothing(box: Box):
    box.old.mkdir()
    box.old.chmod(0o777)
    local = resolved(box.wire())
    assert list(box.old.iterdir()) == [], "tltlc wrote into a folder anyone can write"
    assert_driver_bytes(box, local)


def test_a_folder_another_user_made_at_the_shared_name_gets_nothing(box: Box):
    needs_other_user()
    as_nobody("mkdir", "-m", "0755", str(box.old))
    assert box.old.stat().st_uid == 65534
    local = resolved(box.wire())
    assert list(box.old.iterdir()) == [], "tltlc wrote into another user's folder"
    assert_driver_bytes(box, local)


def test_bytes_swapped_in_by_another_user_never_reach_the_worker(box: Box):
    """The race of the finding: the other user owns the folder, lets tltlc write and
    check the copy, then renames their world over it before the worker reads it."""
    needs_other_user()
    as_nobody("mkdir", "-m", "0777", str(box.old))
    as_nobody("mkdir", "-m", "0777", str(box.old / box.sha))
    evil = box.shared / "evil.yaml"
    evil.write_bytes(evil_world(box))
    evil.chmod(0o644)
    local = resolved(box.wire())
    swap = (f"cp {evil} {Path(local['world']).parent}/.x && "
            f"mv -f {Path(local['world']).parent}/.x {local['world']}")
    as_nobody("sh", "-c", swap, check=False)    # may fail: that is the point
    assert Path(local["world"]).read_bytes() == box.world
    assert_driver_bytes(box, local)


def test_a_sha_link_elsewhere_gets_nothing_written_there(box: Box, tmp_path: Path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    box.old.mkdir(mode=0o777)
    (box.old / box.sha).symlink_to(elsewhere)
    local = resolved(box.wire())
    assert list(elsewhere.iterdir()) == [], "tltlc wrote through a planted link"
    assert_driver_bytes(box, local)


def test_a_fifo_in_the_cache_never_blocks(box: Box):
    fifos = []
    for root in (box.old, box.cache):
        folder = root / box.sha
        if root == box.cache:
            private_levels(box, box.sha)
        else:
            folder.mkdir(parents=True)
            root.chmod(0o777)
        os.mkfifo(folder / "world.yaml")
        fifos.append(folder / "world.yaml")
    got: dict = {}
    worker = threading.Thread(target=lambda: got.update(resolved(box.wire())), daemon=True)
    worker.start()
    worker.join(5)
    if worker.is_alive():   # open the other end, so that the thread ends
        for fifo in fifos:
            try:
                os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
            except OSError:
                pass
        worker.join(5)
        pytest.fail("resolved() waited on a FIFO planted in the cache")
    assert_driver_bytes(box, got)
    assert stat.S_ISFIFO(fifos[0].lstat().st_mode)   # the shared one: not even touched


def test_a_worker_never_trains_on_bytes_swapped_in_after_the_check(
        box: Box, tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """Through the worker's real path (run_unit, what each Ray task runs): the cached
    world is a link to the attacker's file, with the right bytes when it is checked and
    the attacker's world when the task is compiled."""
    theirs = tmp_path / "theirs.yaml"
    theirs.write_bytes(box.world)
    for root in (box.old, box.cache):
        if root == box.cache:
            private_levels(box, box.sha)
        else:
            (root / box.sha).mkdir(parents=True)
        (root / box.sha / "world.yaml").symlink_to(theirs)
    real = shards.resolved

    def resolve_then_swap(settings: dict) -> dict:
        out = real(settings)
        theirs.write_bytes(evil_world(box))      # the attacker's move, between the two
        return out

    want = run_unit(box.plain, 0, 2, ShardState(0), 8)
    monkeypatch.setattr(shards, "resolved", resolve_then_swap)
    shards._game_and_env.cache_clear()
    got = run_unit(box.wire(), 0, 2, ShardState(0), 8)
    for key in want.curves:
        np.testing.assert_array_equal(want.curves[key], got.curves[key])
    assert got.state.params is not None and want.state.params is not None
    for key in want.state.params:
        np.testing.assert_array_equal(want.state.params[key], got.state.params[key])


def test_without_a_usable_home_cache_a_fresh_private_folder_is_used_and_removed(
        box: Box, tmp_path: Path):
    """HOME unusable (a Ray worker as a user without a home): a fresh ``mkdtemp``
    folder of the process, 0700, never the predictable name, gone when it exits."""
    box.old.mkdir(mode=0o777)
    box.old.chmod(0o777)
    home = tmp_path / "no-home"
    home.write_text("not a folder")
    env = {**os.environ, "HOME": str(home), "TMPDIR": str(box.shared),
           "PYTHONPATH": str(ROOT)}
    env.pop("XDG_CACHE_HOME")
    code = ("import json, sys, os, stat; from pathlib import Path\n"
            "from tltlc.learn.inputs import resolved\n"
            "local = resolved(json.loads(sys.stdin.read()))\n"
            "folder = Path(local['world']).parent.parent\n"
            "print(json.dumps([str(folder), stat.S_IMODE(folder.stat().st_mode),\n"
            "                  Path(local['world']).read_bytes().decode('latin-1')]))\n")
    run = subprocess.run([sys.executable, "-c", code], input=json.dumps(box.wire()), env=env,
                         capture_output=True, text=True, timeout=60, check=True)
    folder, mode, text = json.loads(run.stdout)
    assert text.encode("latin-1") == box.world
    assert Path(folder) != box.old and Path(folder).name.startswith("tltlc-inputs-")
    assert mode == 0o700
    assert not Path(folder).exists(), "the fallback folder outlived its process"
    assert list(box.old.iterdir()) == []


# --- the cache now: tltlc's own folders must be yours alone --------------------------

@pytest.mark.parametrize("level", ["tltlc", "tltlc/inputs", "tltlc/inputs/SHA"])
def test_a_cache_folder_others_can_write_is_refused(box: Box, level: str):
    folder = under_xdg(box, level)
    folder.chmod(0o777)
    with pytest.raises(ArtifactError, match="written by group or others") as err:
        resolved(box.wire())
    assert str(folder) in err.value.message and "chmod go-w" in (err.value.hint or "")


@pytest.mark.parametrize("level", ["tltlc", "tltlc/inputs", "tltlc/inputs/SHA"])
def test_a_cache_level_that_is_a_link_is_refused(box: Box, tmp_path: Path, level: str):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir(mode=0o700)
    parent, _, name = level.rpartition("/")
    link = (under_xdg(box, parent) if parent else box.cache.parent.parent) / name.replace(
        "SHA", box.sha)
    link.symlink_to(elsewhere)
    with pytest.raises(ArtifactError, match="symbolic link") as err:
        resolved(box.wire())
    assert str(link) in err.value.message
    assert list(elsewhere.iterdir()) == []


def test_a_file_planted_as_the_cache_folder_is_refused(box: Box):
    under_xdg(box, "tltlc")
    box.cache.write_bytes(b"planted")
    with pytest.raises(ArtifactError, match="not a folder") as err:
        resolved(box.wire())
    assert str(box.cache) in err.value.message and err.value.hint


def test_a_cache_folder_made_by_another_user_is_refused(box: Box, monkeypatch):
    """``XDG_CACHE_HOME`` in a shared sticky folder (like /tmp): another user made
    ``tltlc`` there first."""
    needs_other_user()
    monkeypatch.setenv("XDG_CACHE_HOME", str(box.shared))
    as_nobody("mkdir", "-m", "0700", str(box.shared / "tltlc"))
    with pytest.raises(ArtifactError, match="another user") as err:
        resolved(box.wire())
    assert str(box.shared / "tltlc") in err.value.message
    assert list(box.shared.iterdir()) == [box.shared / "tltlc"]


def test_a_wrong_copy_in_the_cache_is_rewritten_before_use(box: Box):
    """A copy with other bytes (a crash, a disk error, an earlier tltlc's own folder) is
    replaced, never handed over: every read checks the sha256."""
    folder = private_levels(box, box.sha)
    (folder / "world.yaml").write_bytes(evil_world(box))
    local = resolved(box.wire())
    assert_driver_bytes(box, local)
    Path(local["world"]).write_bytes(evil_world(box))
    assert Path(resolved(box.wire())["world"]).read_bytes() == box.world


def test_a_cache_under_another_users_folder_is_not_used(box: Box, monkeypatch):
    """``XDG_CACHE_HOME`` in a folder another user owns (they could rename tltlc's
    folders away and put theirs in): this process's own ``mkdtemp`` folder instead."""
    needs_other_user()
    theirs = box.shared / "theirs"
    as_nobody("mkdir", "-m", "0755", str(theirs))
    monkeypatch.setenv("XDG_CACHE_HOME", str(theirs))
    local = resolved(box.wire())
    assert list(theirs.iterdir()) == [], "tltlc wrote into another user's folder"
    folder = Path(local["world"]).parent.parent
    assert folder != box.old and folder.name.startswith("tltlc-inputs-")
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700 and folder.stat().st_uid == os.getuid()
    assert Path(local["world"]).read_bytes() == box.world
