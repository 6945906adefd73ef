"""The run set-up cache (issue 26, item 3; tltlc.learn.setup_cache, docs/learning.md,
"Set-up cache"): the world searches before a training's first episode are computed once per
task and read back by later runs, resumes, shard processes and the runs of a sweep, with
the same bytes as without the cache; a damaged file is ignored and rewritten; the set-up
runs after the memory preflight; Ctrl-C during it writes nothing.

The suite's paper task is far below :data:`~tltlc.learn.setup_cache.CACHE_MIN_WORK` (its
set-up takes a tenth of a second): the tests lower the bound to cache it."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import tltlc.product.reach as reach_module
import tltlc.product.togo as togo_module
from tltlc.cli import app
from tltlc.errors import PlanError
from tltlc.learn import TrainConfig
from tltlc.learn import setup_cache as sc
from tltlc.learn.runs import load_game
from tltlc.learn.train import TrainingInterrupted, train
from tltlc.product.togo import time_to_go
from tltlc.resources import ResourceError
from tltlc.sweep import driver
from tltlc.sweep.driver import sweep
from tltlc.world.load import load_world

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "specs" / "suite" / "paper"
SPEC, WORLD = str(PAPER / "spec.tltl"), str(PAPER / "world.yaml")
RESULTS = ("policy.npz", "curves.npz", "checkpoint.npz", "metrics.csv")


def config(reward: str | None = None, episodes: int = 16, **kw) -> TrainConfig:
    extra = {} if reward is None else {"reward": reward}
    return TrainConfig.of(spec=SPEC, world=WORLD, seeds=2, episodes=episodes, **extra, **kw)


def results(run: Path) -> dict[str, bytes]:
    return {name: (run / name).read_bytes() for name in RESULTS}


def snapshot(folder: Path) -> dict[str, tuple[bytes, int]]:
    return {str(p.relative_to(folder)): (p.read_bytes(), p.stat().st_mtime_ns)
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def cached(monkeypatch):
    """Every set-up is worth caching."""
    monkeypatch.setattr(sc, "CACHE_MIN_WORK", 0)


@pytest.fixture
def count(monkeypatch) -> list[str]:
    """The pieces the set-up computes in this process, in order."""
    calls: list[str] = []
    real = sc.compute_piece

    def counting(game, piece):
        calls.append(piece)
        return real(game, piece)

    monkeypatch.setattr(sc, "compute_piece", counting)
    return calls


def no_search_here(monkeypatch) -> None:
    """Make the world searches fail in this process and the workers it forks: whatever
    still runs must have read them from the cache."""
    def refuse(*a, **k):
        raise AssertionError("a world search ran although the set-up cache holds it")

    monkeypatch.setattr(sc, "world_edges", refuse)
    monkeypatch.setattr(sc, "time_to_go", refuse)
    monkeypatch.setattr(togo_module, "time_to_go", refuse)      # VecEnv's own
    monkeypatch.setattr(reach_module, "world_edges", refuse)    # Task.world_energy's own


# ------------------------------------------------------------------ the same bytes


@pytest.mark.parametrize(("reward", "workers"), [(None, 1), (None, 2), ("original+phi", 2)])
def test_cached_set_up_gives_the_same_bytes(tmp_path, monkeypatch, cached, count, reward,
                                            workers):
    """The default recipe (togo) and a phi reward (the world energy Jw), in one process and
    in two worker processes: training with the set-up computed and cached, then from the
    cache (the searches made to fail), gives the bytes of training without a cache."""
    cfg = config(reward)
    with monkeypatch.context() as m:
        m.setattr(sc, "CACHE_MIN_WORK", 10**30)              # nothing is cached
        plain = train(cfg, tmp_path / "plain", progress=False, workers=workers)
    assert plain.setup_from == "uncached" and not (tmp_path / "plain" / "setup").exists()
    # uncached, the driver computes the time-to-go table only for its own environment
    assert count == (["edges", "togo"] if reward is None and workers == 1 else ["edges"])
    count.clear()
    first = train(cfg, tmp_path / "first", progress=False, workers=workers)
    want = ["edges", "togo"] if reward is None else ["edges"]
    assert first.setup_from == "computed" and count == want
    files = list((tmp_path / "first" / "setup").iterdir())
    assert len(files) == 1 and files[0].suffix == ".npz"
    assert len(files[0].stem) == sc.NAME_DIGITS
    shared = tmp_path / "first" / "setup"
    with monkeypatch.context() as m:
        no_search_here(m)
        again = train(cfg, tmp_path / "again", progress=False, workers=workers,
                      setup_dir=shared)
    assert again.setup_from == "cache" and count == want     # nothing computed again
    assert not (tmp_path / "again" / "setup").exists()       # the shared folder was used
    for run in ("first", "again"):
        assert results(tmp_path / run) == results(tmp_path / "plain"), run


@pytest.mark.parametrize("dense", [True, False])
def test_time_to_go_from_arrays_is_the_same_table(monkeypatch, dense):
    """The table rebuilt from its arrays finds every reachable tuple's row, by the dense
    code array or (past DENSE_TUPLES codes) by the sorted codes."""
    if not dense:
        monkeypatch.setattr(togo_module, "DENSE_TUPLES", 0)
    game = load_game(config())
    tg = time_to_go(game.world, game.fspa, predicates=game.predicates)
    back = type(tg).from_arrays(tg.arrays())
    pos = tg.graph.pos[:tg.table.shape[0]]
    assert np.array_equal(back.ids(pos), tg.ids(pos))
    for q in range(game.fspa.num_states):
        qs = np.full(len(pos), q)
        assert np.array_equal(back(pos, qs), tg(pos, qs))
    assert back.finite_max == tg.finite_max
    assert (back.graph._dense is not None) == dense


def test_resume_reads_the_run_cache(tmp_path, monkeypatch, cached, count):
    """A run interrupted mid-training resumes from its own RUN/setup/ without searching,
    to the bytes of an uninterrupted run."""
    cfg = config(episodes=32)
    whole = train(cfg, tmp_path / "whole", progress=False)
    assert whole.setup_from == "computed"

    def stop(e: int) -> None:
        if e >= 16:
            raise KeyboardInterrupt

    with pytest.raises(TrainingInterrupted):
        train(cfg, tmp_path / "cut", progress=False, on_episode=stop)
    count.clear()
    with monkeypatch.context() as m:
        no_search_here(m)
        done = train(cfg, tmp_path / "cut", resume=True, progress=False)
    assert done.setup_from == "cache" and count == []
    assert results(tmp_path / "cut") == results(tmp_path / "whole")


def test_uncached_below_the_bound(tmp_path, count):
    """At the default bound the paper task's quick set-up is computed and not cached: the
    run folder holds the run's files only."""
    done = train(config(), tmp_path / "run", progress=False)
    assert done.setup_from == "uncached" and count == ["edges", "togo"]
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == sorted(RESULTS + (
        "config.json",))


# ------------------------------------------------------------------ damage


def _damages(path: Path, game, inputs) -> dict:
    """Ways to spoil the cache file at ``path``, each a function that does it."""
    good = path.read_bytes()
    with np.load(path, allow_pickle=False) as z:
        members = {k: z[k] for k in z.files}
    header = json.loads(str(members["header"][()]))

    def rewrite(**arrays):
        with path.open("wb") as fh:
            np.savez(fh, **arrays)

    def other_header(**change):
        h = {**header, **change}
        rewrite(**{**members, "header": np.array(json.dumps(h))})

    return {
        "truncated": lambda: path.write_bytes(good[: len(good) // 2]),
        "empty": lambda: path.write_bytes(b""),
        "not a zip": lambda: path.write_bytes(b"PK\x03\x04 not really" * 10),
        # the middle of the file is in the time-to-go table's bytes: its CRC-32 fails
        "bit flip": lambda: path.write_bytes(good[:len(good) // 2]
                                             + bytes([good[len(good) // 2] ^ 1])
                                             + good[len(good) // 2 + 1:]),
        "a key missing": lambda: rewrite(**{k: v for k, v in members.items()
                                            if k != "togo_codes"}),
        "a key more": lambda: rewrite(**members, extra=np.zeros(3)),
        "wrong dtype": lambda: rewrite(**{**members, "togo_table":
                                          members["togo_table"].astype(np.float32)}),
        "wrong shape": lambda: rewrite(**{**members, "edges": members["edges"][:-1]}),
        "other inputs": lambda: other_header(inputs={**inputs, "world_sha256": "0" * 64}),
        "other version": lambda: other_header(version=sc.VERSION + 1),
        "object array": lambda: rewrite(**{**members, "edges":
                                           np.array([None, 1], dtype=object)}),
        "a folder": lambda: (path.unlink(), path.mkdir()),
    }


def test_a_damaged_cache_is_ignored_and_rebuilt(tmp_path, cached):
    cfg = config()
    game = load_game(cfg)
    folder = tmp_path / "setup"
    first = sc.prepare(game, cfg, folder)
    assert first.source == "computed" and first.path is not None
    path = first.path
    good = path.read_bytes()
    inputs = sc.address_inputs(game)
    assert sc.load(path, game, inputs).keys() == {"edges", "togo"}
    for name, spoil in _damages(path, game, inputs).items():
        spoil()
        assert sc.load(path, game, inputs) == {}, name
        if path.is_dir():
            path.rmdir()
        again = sc.prepare(load_game(cfg), cfg, folder)
        assert again.source == "computed", name
        assert path.read_bytes() == good, name        # rewritten, the same bytes
        assert again.edges == first.edges
        assert np.array_equal(again.togo.table, first.togo.table)


def test_a_partial_cache_is_completed(tmp_path, cached, count):
    """A run without the togo reward caches the world edges alone; a later run with it
    reads them and computes only the time-to-go table, and the file then holds both."""
    folder = tmp_path / "setup"
    a = sc.prepare(load_game(config("original+rho+J")), config("original+rho+J"), folder)
    assert a.source == "computed" and count == ["edges"] and a.togo is None
    b = sc.prepare(load_game(config()), config(), folder)
    assert b.source == "cache+computed" and count == ["edges", "togo"]
    c = sc.prepare(load_game(config()), config(), folder)
    assert c.source == "cache" and count == ["edges", "togo"] and c.togo is not None
    assert [p.name for p in folder.iterdir()] == [a.path.name]


def test_a_refused_world_search_is_cached(tmp_path, monkeypatch, cached):
    """The world search's refusal (a world too large) is kept like its result: read back,
    it is the same PlanError, and the run's metrics fall back to J as without a cache."""
    def too_big(*a, **k):
        raise PlanError("the world search would visit too many states", hint="a hint")

    cfg = config("original+rho+J")
    with monkeypatch.context() as m:
        m.setattr(sc, "world_edges", too_big)
        first = sc.prepare(load_game(cfg), cfg, tmp_path / "setup")
    assert isinstance(first.edges, PlanError)
    game = load_game(cfg)
    back = sc.prepare(game, cfg, tmp_path / "setup")
    assert back.source == "cache" and isinstance(back.edges, PlanError)
    assert (back.edges.message, back.edges.hint) == (first.edges.message, "a hint")
    game = back.apply(game)
    with pytest.raises(PlanError, match="too many states"):
        game.task.world_energy()


# ------------------------------------------------------------------ order, lines, Ctrl-C


def test_set_up_runs_after_the_preflight(tmp_path, count):
    with pytest.raises(ResourceError):
        train(config(), tmp_path / "run", progress=False, max_memory="1M")
    assert count == [] and not (tmp_path / "run").exists()


def test_progress_lines(tmp_path, cached, capsys):
    train(config(), tmp_path / "run", progress=True)
    err = capsys.readouterr().err.splitlines()
    path = next((tmp_path / "run" / "setup").iterdir())
    line = [ln for ln in err if ln.startswith("set-up: ")]
    assert len(line) == 1, err
    assert line[0].startswith("set-up: world energy and time-to-go table over up to 625 "
                              "position tuples x 12 FSPA states ... ")
    assert line[0].endswith(f" s; cached in {path}"), line
    train(config(episodes=24), tmp_path / "run", resume=True, progress=True)
    err = capsys.readouterr().err.splitlines()
    assert [ln for ln in err if ln.startswith("set-up: ")] == [
        f"set-up: world energy and time-to-go table from cache {path}"]
    train(config(episodes=32), tmp_path / "run", resume=True, progress=False)   # --quiet
    assert "set-up" not in capsys.readouterr().err


def interrupting(monkeypatch, after: int = 0) -> None:
    """Ctrl-C in the set-up: its ``after + 1``-th computed piece raises KeyboardInterrupt
    (as a Ctrl-C in the middle of a world search would)."""
    calls: list[str] = []
    real = sc.compute_piece

    def piece(game, what):
        calls.append(what)
        if len(calls) > after:
            raise KeyboardInterrupt
        return real(game, what)

    monkeypatch.setattr(sc, "compute_piece", piece)


def test_ctrl_c_in_set_up_writes_nothing(tmp_path, monkeypatch, cached):
    run = tmp_path / "deep" / "run"
    with monkeypatch.context() as m:
        interrupting(m, after=1)    # the world edges computed, then Ctrl-C in the togo table
        with pytest.raises(TrainingInterrupted) as info:
            train(config(), run, progress=False)
    assert info.value.message == "interrupted during set-up; nothing was written"
    assert info.value.exit_code == 130 and info.value.checkpoint is None
    assert not run.exists()
    # the command line: one line (after the set-up's own, ended), exit code 130
    with monkeypatch.context() as m:
        interrupting(m)
        result = CliRunner().invoke(app, ["train", "--spec", SPEC, "--world", WORLD,
                                          "--seeds", "2", "--episodes", "16", "-o", str(run)])
    assert result.exit_code == 130, result.output
    # (the world file's warnings, if any, come first)
    lines = [ln for ln in result.stderr.splitlines() if not ln.startswith("warning: ")]
    assert len(lines) == 2, lines
    assert lines[0].startswith("set-up: world energy and time-to-go table over ") and \
        lines[0].endswith(" ... interrupted"), lines
    assert lines[1] == "error: interrupted during set-up; nothing was written", lines
    assert result.stdout == "" and not run.exists()


def test_ctrl_c_in_the_set_up_of_a_resume_leaves_the_run(tmp_path, monkeypatch, cached):
    run = tmp_path / "run"
    train(config(), run, progress=False)
    for f in (run / "setup").iterdir():
        f.unlink()                   # the resume computes its set-up again
    before = snapshot(run)
    with monkeypatch.context() as m:
        interrupting(m)
        with pytest.raises(TrainingInterrupted) as info:
            train(config(episodes=24), run, resume=True, progress=False)
    assert info.value.message == "interrupted during set-up; the run folder is as it was"
    assert snapshot(run) == before
    done = train(config(episodes=24), run, resume=True, progress=False)
    assert done.setup_from == "computed" and done.episodes == 24


# ------------------------------------------------------------------ a sweep


def sweep_file(tmp: Path) -> Path:
    text = "\n".join([
        "format: tltlc.sweep", "version: 1", "tasks:",
        f"  - {{name: paper, spec: {SPEC}, world: {WORLD}}}",
        "configs:",
        "  ppo-default: {}",
        "  ppo-phi: {reward: original+phi}",
        "  gaps: {algo: gaps, memory: 3, reward: original+rho+J, observation: vertex}",
        "seeds: {count: 2}", "episodes: 16", "evaluate: {episodes: 4}", "shards: 2", ""])
    path = tmp / "s.sweep.yaml"
    path.write_text(text)
    return path


def test_a_sweep_computes_a_task_set_up_once(tmp_path, monkeypatch, cached, count):
    """One task x 3 configurations: the first run computes the world edges and the
    time-to-go table into OUT/setup/, the two others (and every shard process, whose
    searches are made to fail) read them; timing.json and the summary's Timing table say
    so; the run folders are those of a sweep without the cache, byte for byte."""
    import tltlc.learn.train as train_module

    path = sweep_file(tmp_path)
    real_prepare = train_module.prepare

    def uncached(*a, **k):   # a sweep caches every set-up: this one none
        return real_prepare(*a, **{**k, "always": False})

    with monkeypatch.context() as m:
        m.setattr(sc, "CACHE_MIN_WORK", 10**30)
        m.setattr(train_module, "prepare", uncached)
        sweep(path, tmp_path / "plain", progress=False)
    assert not (tmp_path / "plain" / "setup").exists()
    count.clear()
    real_edges, real_evaluate = reach_module.world_edges, driver.evaluate

    def evaluate(*a, **k):   # (evaluate's end-state table searches the world on its own)
        with monkeypatch.context() as inner:
            inner.setattr(reach_module, "world_edges", real_edges)
            return real_evaluate(*a, **k)

    with monkeypatch.context() as m:
        m.setattr(togo_module, "time_to_go", no_search)     # the shards' processes
        m.setattr(reach_module, "world_edges", no_search)
        m.setattr(driver, "evaluate", evaluate)
        result = sweep(path, tmp_path / "out", progress=False)
    assert count == ["edges", "togo"]                        # once, by the first run
    out = tmp_path / "out"
    timing = json.loads((out / "timing.json").read_text())["runs"]
    assert [timing[f"paper/{c}"]["setup_from"] for c in ("ppo-default", "ppo-phi", "gaps")] \
        == [["computed"], ["cache"], ["cache"]]
    assert all(isinstance(timing[k]["setup_seconds"], float) for k in timing)
    md = (out / "summary.md").read_text()
    assert "| set-up | set-up from |" in md
    rows = {ln.split(" | ")[0].lstrip("| "): ln for ln in md.splitlines()
            if ln.startswith("| paper/")}
    assert " | computed | " in rows["paper/ppo-default"]
    assert " | cache | " in rows["paper/ppo-phi"] and " | cache | " in rows["paper/gaps"]
    assert len(list((out / "setup").iterdir())) == 1
    assert [r.status for r in result.runs] == ["trained"] * 3
    for c in ("ppo-default", "ppo-phi", "gaps"):
        assert results(out / "paper" / c) == results(tmp_path / "plain" / "paper" / c), c


def test_a_sweep_caches_a_small_task_too(tmp_path):
    """Below CACHE_MIN_WORK a run of its own keeps no setup/, but a sweep shares every
    set-up: the suite's paper task is computed by its first run only."""
    assert sc.work(load_world(ROOT / "specs" / "suite" / "paper" / "world.yaml")) \
        < sc.CACHE_MIN_WORK
    sweep(sweep_file(tmp_path), tmp_path / "out", progress=False)
    timing = json.loads((tmp_path / "out" / "timing.json").read_text())["runs"]
    assert [timing[f"paper/{c}"]["setup_from"] for c in ("ppo-default", "ppo-phi", "gaps")] \
        == [["computed"], ["cache"], ["cache"]]
    assert not (tmp_path / "out" / "paper" / "ppo-default" / "setup").exists()


def no_search(*a, **k):
    raise AssertionError("a shard process searched the world although the cache holds it")


def test_timing_table_of_an_older_timing_file():
    from tltlc.sweep.summary import timing_markdown

    lines = timing_markdown({"runs": {"t/c": {"wall_seconds": 1.0, "train_seconds": 0.5,
                                              "cpu_seconds": 0.7, "calls": 1,
                                              "executor": "local", "shards": 1}}})
    assert "| t/c | 1.0 s | – | – | 0.5 s | 0.7 s | 1 | local | 1 |" in lines


def test_zip_members_are_checked_before_reading(tmp_path, cached):
    """A member larger than its header's shape allows is refused from the zip's directory,
    before it is read (a crafted file cannot make the loader allocate without bound)."""
    cfg = config()
    game = load_game(cfg)
    setup = sc.prepare(game, cfg, tmp_path / "setup")
    path = setup.path
    with np.load(path, allow_pickle=False) as z:
        members = {k: z[k] for k in z.files}
    big = np.zeros((members["edges"].shape[0] + 10**4, 2), dtype=np.int64)
    with zipfile.ZipFile(path, "w") as zf:
        for k, v in {**members, "edges": big}.items():
            with zf.open(f"{k}.npy", "w") as fh:
                np.lib.format.write_array(fh, v, allow_pickle=False)
    assert sc.load(path, game, sc.address_inputs(game)) == {}
