"""Row-packed learner state (tltlc/learn/packing.py): lossless, splittable by seeds, small
where training has touched few rows, and readable from the dense checkpoints written before
it (the old meaning of PPO's best parameters included)."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from tests.test_learn import PAPER_SPEC, PAPER_WORLD, paper
from tltlc.cli import app
from tltlc.learn.algos import algorithm
from tltlc.learn.curves import Curves
from tltlc.learn.packing import MASK, ROWS, pack, slice_state, unpack
from tltlc.learn.shards import Shard, merge_params
from tltlc.learn.train import train


def _table(rng: np.random.Generator, S: int = 5, R: int = 7, K: int = 3) -> np.ndarray:
    """A table whose rows are mostly the reference (0 / -inf), a few changed, with the
    values a comparison by value would lose: -0.0 against 0.0, NaN."""
    ref = np.zeros((1, 1, K))
    ref[..., -1] = -np.inf
    t = np.broadcast_to(ref, (S, R, K)).copy()
    hit = rng.random((S, R)) < 0.3
    t[hit] = rng.normal(size=(int(hit.sum()), K))
    t[0, 0, 0] = -0.0                       # bits differ from the reference's +0.0
    t[1, 2, 1] = np.nan
    return t


def test_pack_then_unpack_is_bit_for_bit_and_keeps_only_changed_rows():
    rng = np.random.default_rng(3)
    t = _table(rng)
    ref = np.zeros((1, 1, t.shape[-1]))
    ref[..., -1] = -np.inf
    out: dict[str, np.ndarray] = {}
    pack(out, "x", t, ref)
    mask = out[MASK + "x"]
    # the oracle: a row is kept iff some entry's bits differ from the reference's
    naive = np.array([[t[s, r].tobytes() != ref[0, 0].tobytes() for r in range(t.shape[1])]
                      for s in range(t.shape[0])])
    np.testing.assert_array_equal(mask, naive)
    assert mask[0, 0] and mask[1, 2]       # -0.0 and NaN rows are kept
    assert out[ROWS + "x"].shape == (int(naive.sum()), t.shape[-1])
    back = np.full_like(t, 7.0)
    unpack(out, "x", back, ref)
    assert back.tobytes() == t.tobytes()
    dense = np.full_like(t, 7.0)           # a dense array (an older checkpoint) is taken too
    unpack({"x": t}, "x", dense, ref)
    assert dense.tobytes() == t.tobytes()


def test_a_packed_state_splits_and_merges_by_seeds():
    """The state of seeds lo..hi-1 cut from a packed state equals the packing of those
    seeds alone, and the parts concatenated give the whole again (the shards' merge)."""
    rng = np.random.default_rng(4)
    t = _table(rng, S=6)
    whole: dict[str, np.ndarray] = {}
    pack(whole, "x", t, 0.0)
    whole["tau"] = np.array(0.5)
    parts = []
    for lo, hi in ((0, 2), (2, 3), (3, 6)):
        part = slice_state(whole, lo, hi, ("tau",))
        alone: dict[str, np.ndarray] = {}
        pack(alone, "x", t[lo:hi], 0.0)
        for k in alone:
            assert part[k].tobytes() == alone[k].tobytes() and part[k].shape == alone[k].shape
        parts.append(part)
    merged = merge_params(parts, algorithm("ppo").shared_keys)
    merged.pop("tau")
    whole.pop("tau")
    for k in whole:
        assert merged[k].tobytes() == whole[k].tobytes(), k


@pytest.mark.parametrize("damage", ["mask-shape", "mask-dtype", "count", "missing"])
def test_packed_arrays_that_do_not_fit_are_refused(damage: str):
    out: dict[str, np.ndarray] = {}
    t = _table(np.random.default_rng(5))
    pack(out, "x", t, 0.0)
    if damage == "mask-shape":
        out[MASK + "x"] = out[MASK + "x"][:, :-1]
    elif damage == "mask-dtype":
        out[MASK + "x"] = out[MASK + "x"].astype(np.int8)
    elif damage == "count":
        out[ROWS + "x"] = out[ROWS + "x"][1:]
    else:
        del out[MASK + "x"], out[ROWS + "x"]
    with pytest.raises(KeyError if damage == "missing" else ValueError):
        unpack(out, "x", np.zeros_like(t), 0.0)


def _trained_shard(**kw) -> Shard:
    cfg = paper(algo="ppo", seeds=3, episodes=1000, ppo_select_every=2, **kw)
    shard = Shard(cfg, 0)   # (greedy successes from about 500 episodes on)
    shard.run(0, 800, Curves.empty(1000, 3, shard.H, shard.game.fspa.num_states))
    return shard


def test_ppo_state_is_packed_and_restores_bit_for_bit():
    """The default recipe (a clock in the observation): the checkpoint holds a fraction of
    the rows, and a learner loaded from it has the same state and the same policy."""
    shard = _trained_shard()
    ppo = shard.learner
    assert np.isfinite(ppo.best_steps).any()          # a selection has stored parameters
    state = ppo.checkpoint_arrays()
    assert "theta_action" not in state and "adam_m_a" not in state
    R = ppo.pg.theta_action.shape[0]
    assert 0 < len(state[ROWS + "theta_action"]) < R // 2   # (38 % after 800 episodes)
    assert len(state[ROWS + "best_theta_action"]) < len(state[ROWS + "theta_action"])
    again = Shard(shard.cfg, 800, state, shard.stream.states_at(800))
    for k, v in again.learner.checkpoint_arrays().items():
        assert v.tobytes() == state[k].tobytes(), k
    pol, pol2 = ppo.arrays(), again.learner.arrays()
    for k in pol:
        assert pol[k].tobytes() == pol2[k].tobytes(), k


def _dense_state_as_before_packing(ppo) -> dict[str, np.ndarray]:
    """What checkpoint_arrays wrote before packing: every table dense, and the best
    parameters as the deployed sum of the clocked and the shared action tables."""
    S, n, M, V, A = ppo.S, ppo.n, ppo.M, ppo.V, ppo.pg.A
    sh = (S, n, M, V)
    out = {k: v.copy() for k, v in ppo.pg.shaped().items()}
    out["tau"] = np.array(ppo.tau)
    best = ppo.best_a.reshape(sh + (A,)).copy()
    found = np.isfinite(ppo.best_steps)
    best[found] = ppo._best_action_logits(found)
    out["best_theta_action"] = best
    out["best_theta_node"] = ppo.best_n.reshape(sh + (M,)).copy()
    out["best_steps"] = ppo.best_steps.copy()
    out["checked"] = ppo.checked.copy()
    for k in ("a", "n"):
        K = ppo.m[k].shape[1]
        out["adam_m_" + k] = ppo.m[k].reshape(sh + (K,)).copy()
        out["adam_v_" + k] = ppo.v[k].reshape(sh + (K,)).copy()
    shb = (S, n, M, ppo.pg.period, A)
    out["theta_shared"] = ppo.pg.theta_shared.reshape(shb).copy()
    out["adam_m_b"] = ppo.m["b"].reshape(shb).copy()
    out["adam_v_b"] = ppo.v["b"].reshape(shb).copy()
    out["updates_done"] = ppo.count.copy()
    return out


def test_a_dense_checkpoint_from_before_packing_resumes_to_the_same_run():
    """Resuming from the dense state an earlier tltlc wrote (best parameters as deployed
    sums) gives the same policy, now and after more training, as the run that never
    stopped."""
    shard = _trained_shard()
    old = _dense_state_as_before_packing(shard.learner)
    assert np.isfinite(shard.learner.best_steps).any()
    again = Shard(shard.cfg, 800, old, shard.stream.states_at(800))
    for s in (shard, again):
        s.run(800, 200, Curves.empty(1000, 3, s.H, s.game.fspa.num_states))
    pol, pol2 = shard.learner.arrays(), again.learner.arrays()
    for k in pol:
        assert pol[k].tobytes() == pol2[k].tobytes(), k


def test_a_packed_checkpoint_whose_rows_do_not_fit_is_a_one_line_error(tmp_path):
    cfg = paper(algo="ppo", seeds=2, episodes=16, ppo_batch=4, checkpoint_every=8)
    run = tmp_path / "run"
    train(cfg, run, progress=False)
    with np.load(run / "checkpoint.npz") as z:
        arrays = {k: z[k] for k in z.files}
    arrays["param_" + ROWS + "adam_v_a"] = arrays["param_" + ROWS + "adam_v_a"][1:]
    np.savez(run / "checkpoint.npz", **arrays)
    (run / "policy.npz").unlink()
    result = CliRunner().invoke(app, ["train", "--resume", "--out", str(run), "--quiet",
                                      "--spec", PAPER_SPEC, "--world", PAPER_WORLD],
                                prog_name="tltlc")
    out = result.stdout + result.stderr
    assert result.exit_code == 2, out
    assert "Traceback" not in out and "checkpoint.npz" in out and "adam_v_a" in out, out
