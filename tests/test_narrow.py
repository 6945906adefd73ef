"""VecEnv.narrow/widen (the trainers step only the episodes still playing) and PPO's update
on gathered rows: the same numbers as stepping and updating everything."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tltlc.game.env import make_env
from tltlc.learn.algos.ppo import Ppo
from tltlc.product.dynamics import GameError

SUITE = Path(__file__).resolve().parent.parent / "specs" / "suite"
STATE = ("pos", "bits", "q", "t", "done", "phi", "togo_phi", "own", "_jpos", "_hist")


def env_of(task: str, reward: str, tables: str = "auto"):
    return make_env(str(SUITE / task / "world.yaml"), str(SUITE / task / "spec.tltl"), reward,
                    observation="vertex+services+clock", tables=tables)


def policy(rng: np.random.Generator, B: int, num: np.ndarray) -> np.ndarray:
    """Uniform random actions of every row (given to both environments)."""
    return (rng.random((B, len(num))) * num[None, :]).astype(np.int64)


@pytest.mark.parametrize(("task", "reward", "tables"), [
    ("sequence-hazard", "original+togo+phi", "auto"),
    ("detour", "original+rho+robustness", "auto"),
    ("warehouse", "original+robustness+togo", "direct"),
])
def test_narrowed_rows_step_as_in_the_full_batch(task: str, reward: str, tables: str):
    full, part = env_of(task, reward, tables), env_of(task, reward, tables)
    B = 64
    rng = np.random.default_rng(11)
    full.reset(B)
    part.reset(B)
    num = full.dyn.num_actions
    rows = np.arange(B)                    # part's rows among the full batch
    narrowed = 0
    for _ in range(full.horizon):
        if full.done.all():
            break
        done = part.done
        if done.any() and not done.all():
            part.narrow(~done)
            rows = rows[~done]
            narrowed += 1
        a = policy(rng, B, num)
        obs_f, r_f, end_f, _ = full.step(a, trusted=True)
        obs_p, r_p, end_p, _ = part.step(a[rows], trusted=True)
        np.testing.assert_array_equal(obs_p, obs_f[rows])
        np.testing.assert_array_equal(r_p, r_f[rows])
        np.testing.assert_array_equal(end_p, end_f[rows])
    part.widen()
    assert narrowed > 0 and part.B == B
    for k in STATE:
        if hasattr(full, k):
            np.testing.assert_array_equal(getattr(part, k), getattr(full, k), err_msg=k)
    np.testing.assert_array_equal(part.observe(), full.observe())


def test_narrow_refuses_playing_rows_and_wrong_masks():
    env = env_of("sequence-hazard", "original+togo")
    env.reset(4)
    with pytest.raises(GameError, match="only episodes that are done"):
        env.narrow(np.array([True, False, True, True]))
    with pytest.raises(GameError, match="a mask of the 4 rows"):
        env.narrow(np.array([True, True]))
    env.widen()                            # nothing narrowed: nothing to do
    assert env.B == 4


def one_update(lazy: bool) -> Ppo:
    """One PPO update of 2 seeds x 2 agents with a clock (shared table) from a recorded
    batch of random decisions."""
    rng = np.random.default_rng(5)
    S, n, V, H, B, period = 2, 2, 12, 6, 3, 4           # V = period * H' (a clock of 3)
    ppo = Ppo(S, n, 1, V, np.array([3, 3]), H, batch=B, updates=10, tau=1.0, tau_end=1.0,
              lr=0.1, gamma=0.9, clip=0.2, epochs=2, entropy=0.05, entropy_end=0.05,
              step_cost=0.0, advantage="td", lazy=lazy, period=period)
    C = S * B * n
    obs = rng.integers(0, V, (H, C))
    ppo.rows_a[:] = ppo.col_base[None, :] + obs
    ppo.act[:] = rng.integers(0, 3, (H, C))
    ppo.p_act[:] = 1.0
    ppo.z_act[:] = 3.0
    ppo.rows_n[:] = ppo.rows_a
    ppo.p_node[:] = 1.0
    ppo.z_node[:] = 1.0
    ppo.lengths[:] = rng.integers(1, H + 1, S * B)
    ppo.rew[:] = rng.normal(size=(H, C))
    ppo.update(H)
    return ppo


def test_lazy_adam_and_dense_adam_agree_on_a_first_update():
    """Before any moment decays, lazy Adam (the batch's rows) and dense Adam (the whole
    tables) are the same step: also for the clock-free shared table."""
    lazy, dense = one_update(True), one_update(False)
    assert lazy.pg.theta_shared is not None and np.abs(lazy.pg.theta_shared).max() > 0
    np.testing.assert_allclose(lazy.pg.theta_action, dense.pg.theta_action, rtol=0,
                               atol=1e-12)
    np.testing.assert_allclose(lazy.pg.theta_shared, dense.pg.theta_shared, rtol=0,
                               atol=1e-12)
    np.testing.assert_array_equal(lazy.loss, dense.loss)
