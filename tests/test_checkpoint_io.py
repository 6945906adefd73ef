"""How a checkpoint travels: workers hand their states over in files (tltlc.learn.shards.
spill), the driver writes checkpoint.npz in a thread while training goes on, and what that
thread does wrong is not lost."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from tests.test_learn import assert_same_arrays, interrupted_at, npz, paper
from tltlc.errors import ArtifactError
from tltlc.learn import train as train_module
from tltlc.learn.runs import load_game, read_checkpoint
from tltlc.learn.shards import SPILL_MIN_BYTES, PoolShards, local_executor, spill, split_seeds
from tltlc.learn.train import train


def test_spilled_arrays_come_back_the_same_and_the_file_goes(tmp_path):
    rng = np.random.default_rng(0)
    arrays = {"big": rng.random((SPILL_MIN_BYTES // 8 + 5, 7)),
              "mask": rng.random((40, 2, 1, 20000)) < 0.4,          # bool, large
              "strided": np.arange(600_000, dtype=np.int64).reshape(2, -1)[:, ::2],
              "scalar": np.array(0.25), "text": np.array("{}"),
              "empty": np.zeros((0, 7)), "ints": np.arange(5, dtype=np.int16)}
    path = tmp_path / "state.bin"
    spilled = spill(arrays, str(path))
    assert set(spilled.large) == {"big", "mask", "strided"}
    back = spilled.load()
    assert not path.exists()
    assert sorted(back) == sorted(arrays)
    for k, v in arrays.items():
        assert back[k].dtype == v.dtype and back[k].shape == v.shape, k
        assert np.ascontiguousarray(back[k]).tobytes() == np.ascontiguousarray(v).tobytes(), k


def test_after_a_fetch_the_workers_get_tokens_not_arrays(tmp_path):
    """A checkpoint fetches the live shards' arrays; the chunks after it send the workers
    their tokens only (the arrays would travel back for nothing), and the hand-over
    folder is gone when the engine closes."""
    from tltlc.learn.curves import Curves

    cfg = paper(algo="ppo", seeds=4, episodes=32, ppo_batch=4)
    ranges = split_seeds(cfg.run.seeds, 2)
    engine = PoolShards(cfg, ranges, 0, None, None, [local_executor() for _ in ranges])
    try:
        game = load_game(cfg)
        curves = Curves.empty(32, 4, game.world.horizon, game.fspa.num_states)
        engine.run(0, 16, curves)
        params, rng = engine.snapshot(16)()
        assert len(rng) == 4 and params["mask_theta_action"].shape[0] == 4
        assert all(st.params is None and st.token for st in engine.states)
        spill_dir = engine._spill_dir
        assert spill_dir is not None and os.listdir(spill_dir) == []
        engine.run(16, 16, curves)
        again, _ = engine.snapshot(32)()
        assert again["rows_adam_m_a"].shape[0] > 0
    finally:
        engine.close()
    assert not os.path.exists(spill_dir)


def test_a_checkpoint_written_in_the_background_that_fails_stops_the_training(
        tmp_path, monkeypatch):
    calls = []
    real = train_module.write_checkpoint

    def failing(path, *a, **k):
        calls.append(1)
        if len(calls) == 2:
            raise ArtifactError(f"{path}: cannot write (No space left on device)")
        real(path, *a, **k)

    monkeypatch.setattr(train_module, "write_checkpoint", failing)
    cfg = paper(algo="ppo", seeds=2, episodes=40, ppo_batch=4, checkpoint_every=8)
    with pytest.raises(ArtifactError, match="No space left"):
        train(cfg, tmp_path / "run", progress=False)


def test_ctrl_c_while_a_checkpoint_is_written_waits_for_it(tmp_path, monkeypatch):
    """The checkpoint of episode 8 is still being written (slowly) when Ctrl-C comes after
    episode 12: the interrupt waits, then writes episode 12's, and resuming gives the
    uninterrupted run's files."""
    real = train_module.write_checkpoint

    def slow(path, meta, e, *a, **k):
        if e == 8:
            time.sleep(1.0)
        real(path, meta, e, *a, **k)

    cfg = paper(algo="ppo", seeds=2, episodes=24, ppo_batch=4, checkpoint_every=8)
    train(cfg, tmp_path / "full", progress=False)
    monkeypatch.setattr(train_module, "write_checkpoint", slow)

    run = tmp_path / "cut"
    assert interrupted_at(cfg, run, 12).episode == 12
    assert read_checkpoint(run / "checkpoint.npz").episode == 12
    assert not [p for p in os.listdir(run) if p.endswith(".tmp")]
    monkeypatch.setattr(train_module, "write_checkpoint", real)
    train(cfg, run, resume=True, progress=False)
    for name in ("policy.npz", "curves.npz"):
        assert_same_arrays(npz(tmp_path / "full" / name), npz(run / name))
