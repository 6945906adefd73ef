"""The Ray executor (tltlc/learn/ray_executor.py) on a local Ray cluster the tests start and
stop themselves: byte-identical run folders against a local training, a worker SIGKILLed
mid-chunk (retried, same bytes), errors, and no Ray process left behind."""

from __future__ import annotations

import filecmp
import json
import os
import signal
import sys
import time
from collections.abc import Iterator
from concurrent.futures import Executor, Future
from pathlib import Path

import pytest

ray = pytest.importorskip("ray", reason="Ray is not installed (the optional extra: "
                          "pip install -e '.[ray]'; CI installs it)")

from tltlc.errors import TltlcError  # noqa: E402
from tltlc.learn.config import ConfigError, TrainConfig  # noqa: E402
from tltlc.learn.ray_executor import (  # noqa: E402
    RayCluster,
    RayExecutor,
    _check_reachable,
    ray_executors,
)
from tltlc.learn.shards import is_stateless, local_executor, run_unit  # noqa: E402
from tltlc.learn.train import train  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SUITE = ROOT / "specs" / "suite" / "paper"
RUN_FILES = ("policy.npz", "curves.npz", "checkpoint.npz", "config.json", "metrics.csv")

# the functions below run on Ray workers: pickled by value, as this test module is not
# importable there
ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])


def small(**kw) -> TrainConfig:
    """8 seeds x 96 episodes of the suite's paper task, the default recipe (PPO, whose
    chunk is 48 episodes: two chunks, a checkpoint between them)."""
    base = dict(spec=str(SUITE / "spec.tltl"), world=str(SUITE / "world.yaml"), seeds=8,
                episodes=96, checkpoint_every=48)
    base.update(kw)
    return TrainConfig.of(**base)


# ----------------------------------------------------------- processes of this test


def _ppid(pid: int) -> int | None:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return int(f.read().rsplit(")", 1)[1].split()[1])
    except (OSError, IndexError, ValueError):
        return None


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except OSError:
        return False


def descendants(root: int) -> set[int]:
    """The live processes below ``root`` (Linux /proc)."""
    children: dict[int, list[int]] = {}
    for name in os.listdir("/proc"):
        if name.isdigit():
            parent = _ppid(int(name))
            if parent is not None:
                children.setdefault(parent, []).append(int(name))
    out: set[int] = set()
    todo = [root]
    while todo:
        for c in children.get(todo.pop(), []):
            if c not in out:
                out.add(c)
                todo.append(c)
    return {p for p in out if _alive(p)}


def mentioning(text: str) -> set[int]:
    """The live processes whose command line contains ``text`` (a cluster's temp dir)."""
    found = set()
    for name in os.listdir("/proc"):
        if name.isdigit() and int(name) != os.getpid():
            try:
                with open(f"/proc/{name}/cmdline", "rb") as f:
                    if text.encode() in f.read() and _alive(int(name)):
                        found.add(int(name))
            except OSError:
                pass
    return found


def assert_all_ended(pids: set[int], temp_dir: str, timeout: float = 20.0) -> None:
    """Every process in ``pids`` and every one naming ``temp_dir`` has ended (Ray's
    shutdown kills its processes; give them ``timeout`` seconds)."""
    deadline = time.monotonic() + timeout
    while True:
        left = {p for p in pids if _alive(p)} | mentioning(temp_dir)
        if not left or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    assert not left, f"Ray processes left behind: {sorted(left)}"


def cluster_pid(c: RayCluster) -> int:
    return c(1)[0].submit(os.getpid).result(timeout=60)


@pytest.fixture(scope="module")
def cluster() -> Iterator[RayCluster]:
    """A local Ray cluster of 2 CPUs for this module; afterwards no process of it remains."""
    before = descendants(os.getpid())
    c = ray_executors(None, num_cpus=2, chunk_episodes=48)  # 2-3 chunks a run
    assert c.owned and c.temp_dir is not None and Path(c.temp_dir).is_dir()
    temp_dir = c.temp_dir
    try:
        assert cluster_pid(c) != os.getpid()   # the workers exist
        started = descendants(os.getpid()) - before
        assert started, "a local Ray cluster runs processes below this one"
        yield c
    finally:
        c.close()
    assert not ray.is_initialized() and not Path(temp_dir).exists()
    assert_all_ended(started, temp_dir)


# ------------------------------------------------------------------------- tests


def same_run_folders(a: Path, b: Path) -> None:
    for name in RUN_FILES:
        assert filecmp.cmp(a / name, b / name, shallow=False), name


def test_ray_executors_are_stateless_and_local_ones_are_not(cluster: RayCluster):
    ex = cluster(3)
    assert len(ex) == 3 and all(is_stateless(e) for e in ex)
    local = local_executor()
    try:
        assert not is_stateless(local)
    finally:
        local.shutdown()


def test_ray_gives_the_local_run_byte_for_byte(cluster: RayCluster, tmp_path: Path):
    """train locally (one process) and on Ray with the seeds in 4 shards: the same files."""
    cfg = small()
    train(cfg, tmp_path / "local", progress=False, workers=1)
    res = train(cfg, tmp_path / "ray", progress=False, workers=4, executors=cluster)
    assert res.workers == 4 and res.episodes == 96
    same_run_folders(tmp_path / "local", tmp_path / "ray")


def kill_once(marker: str, fn, *args, **kw):
    """On a Ray worker: the first time a chunk of seeds 2.. from episode 48 on runs, do
    half of it and SIGKILL this worker process (mid-chunk); every other call runs ``fn``."""
    if fn is run_unit and args[1] == 2 and args[3].episode >= 48:
        try:
            fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            pass
        else:
            os.write(fd, str(os.getpid()).encode())
            os.close(fd)
            settings, lo, hi, state, episodes = args
            run_unit(settings, lo, hi, state, episodes // 2, full=True)  # half the chunk
            os.kill(os.getpid(), signal.SIGKILL)
    return fn(*args, **kw)


class KillingExecutor(Executor):
    """Submits every call through :func:`kill_once` to a Ray executor."""

    stateless = True

    def __init__(self, inner: Executor, marker: Path):
        self.inner, self.marker = inner, str(marker)

    def submit(self, fn, /, *args, **kw) -> Future:
        return self.inner.submit(kill_once, self.marker, fn, *args, **kw)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self.inner.shutdown(wait, cancel_futures=cancel_futures)


def test_a_worker_killed_mid_chunk_is_retried_and_changes_nothing(cluster: RayCluster,
                                                                  tmp_path: Path):
    cfg = small(episodes=144)
    train(cfg, tmp_path / "local", progress=False, workers=1)
    marker = tmp_path / "killed"
    res = train(cfg, tmp_path / "ray", progress=False, workers=4,
                executors=lambda k: [KillingExecutor(e, marker) for e in cluster(k)])
    assert marker.exists(), "no worker was killed"
    killed = int(marker.read_text())
    assert killed != os.getpid() and not _alive(killed)
    assert res.episodes == 144
    same_run_folders(tmp_path / "local", tmp_path / "ray")


def raise_config_error(log: str) -> None:
    with open(log, "a") as f:
        f.write("ran\n")
    raise ConfigError("no such setting", key="alpha", hint="a hint from the worker")


def raise_value_error(log: str) -> None:
    with open(log, "a") as f:
        f.write("ran\n")
    raise ValueError("a bug on the worker")


def test_errors_come_back_as_raised_and_are_not_retried(cluster: RayCluster, tmp_path: Path):
    ex = cluster(1)[0]
    log = tmp_path / "log"
    err = ex.submit(raise_config_error, str(log)).exception(timeout=60)
    assert type(err) is ConfigError and isinstance(err, TltlcError)
    assert err.hint == "a hint from the worker" and err.key == "alpha"
    assert "alpha: no such setting" in err.render()
    bug = ex.submit(raise_value_error, str(log)).exception(timeout=60)
    assert type(bug) is ValueError and "a bug on the worker" in str(bug)
    assert log.read_text() == "ran\n" * 2     # each ran once: ordinary errors not retried
    assert ex.submit(divmod, 7, 2).result(timeout=60) == (3, 1)
    ex.shutdown()
    with pytest.raises(RuntimeError):
        ex.submit(divmod, 7, 2)


def test_a_training_error_on_ray_is_the_training_error(cluster: RayCluster, tmp_path: Path):
    """A chunk that fails on a worker stops train with the worker's TltlcError."""
    boom = tmp_path / "boom"

    class Failing(Executor):
        stateless = True

        def __init__(self, inner: Executor):
            self.inner = inner

        def submit(self, fn, /, *args, **kw) -> Future:
            if fn is run_unit:
                return self.inner.submit(raise_config_error, str(boom))
            return self.inner.submit(fn, *args, **kw)

    with pytest.raises(ConfigError, match="no such setting"):
        train(small(), tmp_path / "run", progress=False, workers=2,
              executors=lambda k: [Failing(e) for e in cluster(k)])



def die() -> None:
    os.kill(os.getpid(), signal.SIGKILL)


def test_a_worker_that_keeps_dying_is_a_tltlc_error(cluster: RayCluster):
    err = RayExecutor(max_retries=1).submit(die).exception(timeout=60)
    assert type(err) is TltlcError and "worker" in str(err) and "died" in str(err)
    assert "ran it 2 times" in (err.hint or "")


def test_ray_chunks_are_longer_and_change_nothing(cluster: RayCluster, tmp_path: Path):
    """Ray's default chunk (500 episodes: the state travels with each) against the 48 of
    this module's cluster and the local executor's 50: the same files. A second
    ray_executors in a process already connected reuses that connection and leaves it."""
    from concurrent.futures import ThreadPoolExecutor

    from tltlc.learn.shards import chunk_of

    assert chunk_of([ThreadPoolExecutor(1)], 8) == 48 and chunk_of(cluster(1), 8) == 48
    assert chunk_of([RayExecutor()], 8) == 496
    cfg = small(episodes=144, checkpoint_every=0)
    train(cfg, tmp_path / "local", progress=False, workers=2)
    again = ray_executors(None)
    assert not again.owned and again.chunk_episodes == 500
    train(cfg, tmp_path / "ray", progress=False, workers=3, executors=again)
    again.close()
    assert ray.is_initialized()
    same_run_folders(tmp_path / "local", tmp_path / "ray")


def test_an_unreachable_address_is_refused_at_once():
    """Ray would retry a dead address for minutes; it is refused in seconds."""
    import socket

    with socket.socket() as s:    # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    with pytest.raises(TltlcError, match="cannot connect to the Ray cluster"):
        _check_reachable(f"127.0.0.1:{port}")   # what ray_executors checks before ray.init
    assert time.monotonic() - t0 < 30
    _check_reachable("auto")                    # left to Ray


def test_a_sweep_on_ray_writes_the_local_sweeps_bytes(cluster: RayCluster, tmp_path: Path):
    """Issue 14's acceptance 2 at the sweep level: one small sweep (2 tasks x 2
    configurations) run with the local executor in one shard, and on Ray in 1 and in 4
    shards: the same run folders and the same summary.json, byte for byte. 4 seeds x 96
    episodes; with ``TLTLC_ACCEPTANCE_SIZE=1`` in the environment, the acceptance's own
    16 seeds x 500 episodes (PPO's batch of 4 episodes then, since 500 is not a multiple of
    the default 8)."""
    from tests.test_sweep import GAPS, files, sweep_text, write
    from tltlc.sweep.driver import sweep

    full = os.environ.get("TLTLC_ACCEPTANCE_SIZE") == "1"
    size = dict(seeds=16, episodes=500, configs={"ppo-batch4": "{ppo_batch: 4}",
                                                 "gaps-paper": GAPS}) if full \
        else dict(seeds=4, episodes=96)
    outs = {}
    for name, shards, factory in (("local", 1, None), ("ray1", 1, cluster),
                                  ("ray4", 4, cluster)):
        path = write(tmp_path, sweep_text(shards=shards, **size),
                     "s.sweep.yaml" if name == "local" else f"{name}.sweep.yaml")
        out = tmp_path / name
        sweep(path, out, executors=factory, progress=False)
        outs[name] = files(out)
    for name in ("ray1", "ray4"):
        same_sweep_files(outs["local"], outs[name])


def same_sweep_files(a: dict[str, bytes], b: dict[str, bytes]) -> None:
    """Two sweeps' outputs (:func:`tests.test_sweep.files`) hold the same files and the
    same bytes, but for what names the folder or the file (report.json's ``run``,
    summary.json's ``sweep``) and the times (summary.md, timing.json)."""
    assert sorted(a) == sorted(b)
    for f in a:
        if f.endswith("report.json"):    # it names its run folder
            ra, rb = json.loads(a[f]), json.loads(b[f])
            assert ra.pop("run") != rb.pop("run") and ra == rb, f
        elif f == "summary.json":
            sa, sb = json.loads(a[f]), json.loads(b[f])
            sa.pop("sweep"), sb.pop("sweep")
            assert sa == sb
        elif f not in ("summary.md", "timing.json"):
            assert a[f] == b[f], f


def test_a_worker_killed_mid_chunk_during_a_sweep_changes_nothing(cluster: RayCluster,
                                                                  tmp_path: Path):
    """Issue 14's acceptance 3 at the sweep level: a Ray worker SIGKILLed in the middle of
    a chunk of a sweep's run; the sweep completes, and its run folders and summary are
    those of an undisturbed local sweep."""
    from tests.test_sweep import files, sweep_text, write
    from tltlc.sweep.driver import sweep

    text = sweep_text(tasks=("paper",), configs={"ppo-default": "{}"}, shards=4, seeds=4,
                      episodes=96)
    sweep(write(tmp_path, text), tmp_path / "local", progress=False)
    marker = tmp_path / "killed"
    result = sweep(write(tmp_path, text, "ray.sweep.yaml"), tmp_path / "ray", progress=False,
                   executors=lambda k: [KillingExecutor(e, marker) for e in cluster(k)])
    assert marker.exists(), "no worker was killed"
    killed = int(marker.read_text())
    assert killed != os.getpid() and not _alive(killed)
    assert [o.status for o in result.runs] == ["trained"]
    same_sweep_files(files(tmp_path / "local"), files(tmp_path / "ray"))


def test_ctrl_c_during_a_ray_sweep_then_resume_gives_the_local_sweeps_bytes(
        cluster: RayCluster, tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """Issue 14's acceptance 3, its second half, on Ray: Ctrl-C on the driver after the
    first chunk of the second run of a Ray sweep (chunks in flight on the workers), then
    ``--resume`` on Ray: the run folders and summary of an uninterrupted local sweep."""
    from tests.test_sweep import files, interrupt_run, sweep_text, write
    from tltlc.sweep.driver import SweepInterrupted, sweep

    text = sweep_text(tasks=("paper",), shards=2, seeds=4, episodes=144)
    sweep(write(tmp_path, text), tmp_path / "local", progress=False)
    calls = interrupt_run(monkeypatch, 2)
    path = write(tmp_path, text, "ray.sweep.yaml")
    with pytest.raises(SweepInterrupted, match="1 of 2 runs done"):
        sweep(path, tmp_path / "ray", progress=False, executors=cluster)
    second = calls[1]
    assert (second / "checkpoint.npz").exists() and not (second / "policy.npz").exists()
    monkeypatch.undo()
    result = sweep(path, tmp_path / "ray", progress=False, executors=cluster, resume=True)
    assert [o.status for o in result.runs] == ["reused", "resumed"]
    same_sweep_files(files(tmp_path / "local"), files(tmp_path / "ray"))
