"""Reward terms: parsing, tables, a worked example by hand, and properties (docs/rewards.md)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import tltlc
from tltlc.automata.energy import energy
from tltlc.game.env import Episode, VecEnv
from tltlc.game.rewards import TERMS, FspaTables, RewardParams, energy_vector, parse_reward
from tltlc.product.dynamics import GameError
from tltlc.world.load import load_world, load_world_text

ROOT = Path(__file__).resolve().parents[1]
PAPER_SPEC = (ROOT / "specs" / "paper" / "spec.tltl").read_text()

# the worked example of docs/rewards.md: a 1 x 4 corridor  [s1] [s3] [ ] [s2]
LINE_WORLD = """
format: tltlc.world
version: 1
name: line
graph: {grid: {rows: 1, cols: 4}}
requests: {s1: {at: [0]}, s2: {at: [3]}, s3: {at: [1]}}
agents:
  r1: {start: 0, services: [s1, s3]}
  r2: {start: 2, services: [s2, s3]}
horizon: 10
"""
N, E, S, W, STAY, OWN, S3 = range(7)  # actions on a grid; OWN serves s1 (r1) or s2 (r2)


def paper_fspa():
    return tltlc.compile_formula(tltlc.parse_spec(PAPER_SPEC).formula)


def paper_world():
    return load_world(ROOT / "specs" / "paper" / "world.yaml")


# ------------------------------------------------------------------ parsing and errors


def test_parse_reward() -> None:
    assert parse_reward("original+rho+J") == ("original", "rho", "J")
    assert parse_reward(" rho + Jw ") == ("rho", "Jw")
    assert parse_reward("+".join(TERMS)) == TERMS


@pytest.mark.parametrize(("text", "message"), [
    ("original+roh", "unknown reward term 'roh'"),
    ("j", "unknown reward term 'j'"),
    ("rho+rho", "appears twice"),
    ("", "malformed reward"),
    ("rho++J", "malformed reward"),
    ("rho+", "malformed reward"),
])
def test_bad_reward_strings(text: str, message: str) -> None:
    with pytest.raises(GameError, match=message) as exc:
        parse_reward(text)
    if "unknown" in message:
        assert "original, robustness, rho, J, Jw, phi" in str(exc.value)


def test_reward_must_be_a_string() -> None:
    with pytest.raises(GameError, match="must be a string"):
        parse_reward(["rho"])  # type: ignore[arg-type]


@pytest.mark.parametrize("reward", ["Jw", "original+phi", "phi+Jw"])
def test_energy_world_defaults_to_the_worlds_own(reward: str) -> None:
    """Without energy_world, VecEnv uses the world's (tltlc compile --world's J), so the same
    random episodes earn the same rewards as with it passed explicitly."""
    from tltlc.product.reach import world_energy

    world, fspa = paper_world(), paper_fspa()
    en = energy(fspa)
    given = VecEnv.of(world, fspa, en, reward, dict(world_energy(world, fspa).J))
    own = VecEnv.of(world, fspa, en, reward)
    rng = np.random.default_rng(3)
    given.reset(16)
    own.reset(16)
    while not given.done.all():
        a = np.stack([rng.integers(0, own.num_actions(i), 16) for i in range(own.n)], axis=1)
        _, r1, d1, _ = given.step(a)
        _, r2, d2, _ = own.step(a)
        assert np.array_equal(r1, r2) and np.array_equal(d1, d2)


@pytest.mark.parametrize(("kw", "message"), [
    ({"gamma": 0.0}, "gamma"), ({"gamma": 1.5}, "gamma"), ({"phi_g": "dist"}, "phi_g"),
    ({"kappa": -1.0}, "kappa"), ({"go_range": 0.0}, "go_range"),
    ({"robustness_clip": math.inf}, "robustness_clip"),
])
def test_bad_parameters(kw: dict, message: str) -> None:
    fspa = paper_fspa()
    with pytest.raises(GameError, match=message):
        VecEnv.of(paper_world(), fspa, energy(fspa), "phi", energy_world=energy(fspa).J, **kw)


def test_energy_vector() -> None:
    assert energy_vector({0: 2.0, 1: None, 2: 0.0}, 3, "J").tolist() == [2.0, 3.0, 0.0]
    assert energy_vector({0: 2.0, 1: None}, 2, "J", none_value=9.0).tolist() == [2.0, 9.0]
    with pytest.raises(GameError, match=r"no value for FSPA state\(s\) \[2\]"):
        energy_vector({0: 1.0, 1: 0.0}, 3, "energy_world")
    with pytest.raises(GameError, match="non-finite"):
        energy_vector({0: math.inf}, 1, "energy_world")


# ------------------------------------------------------------------ automaton tables


def test_delta_table_agrees_with_fspa_step() -> None:
    fspa = paper_fspa()
    fs = FspaTables(fspa, energy(fspa), None, RewardParams(), 0.5, 8.0)
    k = len(fspa.predicates)
    for q in range(fspa.num_states):
        for letter in range(1 << k):
            val = {p: bool(letter >> j & 1) for j, p in enumerate(fspa.predicates)}
            assert fs.delta[q, letter] == fspa.step(q, val)


def test_exit_robustness_cases() -> None:
    """D_q leaves out self-loops and the trap; no exit gives 0; a `true` exit gives rho_max."""
    fspa = tltlc.compile_formula(tltlc.parse_formula("X a & X b"))
    # 0 --true--> 1; 1 --a & b--> final 2; 1 --!a | !b--> trap 3
    fs = FspaTables(fspa, energy(fspa), None, RewardParams(), 0.5, 1.0)
    vals = np.array([[0.3, -2.0], [0.3, 0.7], [-0.1, 5.0]])
    by_state = [fs.exit_robustness(np.full(3, q), vals) for q in range(fspa.num_states)]
    target = {e.target for e in fspa.outgoing(0)}
    assert len(target) == 1 and fspa.outgoing(0)[0].guard == "true"
    final, trap = fspa.finals[0], fspa.trap
    mid = target.pop()
    assert by_state[0].tolist() == [1e6, 1e6, 1e6]
    assert by_state[mid].tolist() == [-2.0, 0.3, -0.1]       # min(a, b); the trap edge is out
    assert by_state[final].tolist() == [0.0] * 3 and by_state[trap].tolist() == [0.0] * 3


def test_trap_counts_as_trap_value_in_J() -> None:
    fspa = paper_fspa()
    en = energy(fspa)
    fs = FspaTables(fspa, en, None, RewardParams(), 0.5, 8.0)
    assert fs.J[fspa.trap] == en.trap_value == 4.0
    assert fs.J[0] == 3.0 and fs.J[fspa.finals[0]] == 0.0


# ------------------------------------------------------------------ the worked example


def test_worked_example_by_hand() -> None:
    """docs/rewards.md, "A worked example": every number below is computed there by hand."""
    world = load_world_text(LINE_WORLD)
    fspa = paper_fspa()
    en = energy(fspa)
    ep = Episode(world, fspa, en, "original+rho+J+phi+robustness", energy_world=en.J,
                 kappa=0.3, phi_g="go", phi_end="zero", order=False)  # the hand numbers
    # x_0: r1 on s1 (go(s1) = 0.5), r2 one step from s3 and s2 -> q_0 = 5
    assert ep.env.q[0] == 5
    # Phi(s_0) = -Jw(5) + 0.3 * g, g = 1 - 1/3 (go(s3) = -0.5: one step away, L = 3)
    assert ep.env.phi[0] == pytest.approx(-2 + 0.3 * (2 / 3), abs=1e-12)

    expected = [
        # actions, obs, q, finished, rho per agent, original, J, phi
        ([OWN, W], (0, 1), 9, ("s1",), (0.5, 0.0), 0.0, 0.0, 0.995 * -1.8 + 1.8),
        ([E, STAY], (1, 1), 10, (), (-0.5, 0.0), 0.0, 1.0, 0.995 * -0.7 + 1.8),
        ([S3, S3], (1, 1), 11, ("s3",), (1.0, 1.0), 1.0, 1.0, 0.0 + 0.7),
    ]
    for acts, obs, q, fin, rho, orig, J, phi in expected:
        o, r, done, info = ep.step(acts)
        terms = info["terms"]
        assert o == obs and info["q"] == q and info["finished"] == fin
        assert terms["rho"] == pytest.approx(rho, abs=1e-12)
        assert terms["original"] == orig and terms["J"] == J
        assert terms["phi"] == pytest.approx(phi, abs=1e-12)
    assert done and info["success"]
    # robustness of the whole trace: min(go(s1)@0, do(s1)@1, go(s3)@2, do(s3)@3, ...) = 0.5
    assert terms["robustness"] == 0.5
    assert r == pytest.approx((1 + 1 + 1 + 0.7 + 0.5,) * 2, abs=1e-12)


def test_worked_example_original_rho_J_totals() -> None:
    world = load_world_text(LINE_WORLD)
    fspa = paper_fspa()
    ep = Episode(world, fspa, energy(fspa), "original+rho+J")
    rewards = [ep.step(a)[1] for a in ([OWN, W], [E, STAY], [S3, S3])]
    assert rewards == [(0.5, 0.0), (0.5, 1.0), (3.0, 3.0)]


# ------------------------------------------------------------------ the paper world


def run_plan(p1: list[int], p2: list[int], reward: str = "rho") -> list[tuple]:
    fspa = paper_fspa()
    ep = Episode(paper_world(), fspa, energy(fspa), reward)
    out = []
    for a, b in zip(p1, p2, strict=True):
        obs, r, done, info = ep.step([a, b])
        out.append((info["q"], info["finished"], r))
    assert done and info["success"]
    return out


def test_rho_punishes_the_service_on_the_paper_world() -> None:
    """docs/rewards.md: the agent whose service moves the FSPA gets r_rho <= -1.5; before,
    r_rho is 0 until the agent is one step from its request."""
    via1 = run_plan([S, S, S, S, W, W, W, OWN, N, N, E, S3], [W, N] + [STAY] * 9 + [S3])
    assert [r for _, _, r in via1] == [
        (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0),
        (0.5, 0.0),     # r1 one step from s1: go(s1) = -0.5 beats do's -1 in D_0
        (-0.5, 0.0),    # r1 on s1: q 0 -> 5, whose exits need do(s1) (-1) or go(s2)
        (-1.5, 0.0),    # r1 serves s1: q 5 -> 9, D_9 = go(s3) = 0.5 - 3
        (1.0, 0.0), (1.0, 0.0),
        (-0.5, 0.0),    # both on s3: q 9 -> 10, D_10 = do(s3) = -1
        (1.0, 1.0),     # the shared service: both removed in x̂, q̂ = 10
    ]
    assert via1[7][:2] == (9, ("s1",))
    via2 = run_plan([W, W, S, S] + [STAY] * 5 + [S3], [W, W, W, N, N, OWN, E, E, S, S3])
    assert [r[1] for _, _, r in via2][3:6] == [0.5, -0.5, -1.5]


def test_rho_of_services_in_random_rollouts() -> None:
    fspa = paper_fspa()
    env = VecEnv.of(paper_world(), fspa, energy(fspa), "rho")
    env.reset(list(range(600)))
    moved, repeat = [], []
    for _ in range(env.horizon):
        q0, active = env.q.copy(), ~env.done
        _, r, _, info = env.step(env.sample_actions())
        fin = info["finished"]
        alone = fin[:, 0] ^ fin[:, 1]
        for i in (0, 1):
            m = active & fin[:, i] & alone
            moved.append(r[m & (info["q"] != q0), i])
            repeat.append(r[m & (info["q"] == q0), i])
    moved, repeat = np.concatenate(moved), np.concatenate(repeat)
    assert len(moved) >= 20 and (moved <= -1.5).all()
    assert (repeat == 0).all()


# ------------------------------------------------------------------ properties


@pytest.mark.parametrize("phi_g", ["go", "rho"])
def test_phi_telescopes_to_minus_phi0(phi_g: str) -> None:
    """Potential-based shaping: sum_t gamma^t r_phi = gamma^T Phi(s_T) - Phi(s_0) = -Phi(s_0)
    for every episode, whatever the policy (Phi = 0 at the end)."""
    fspa = paper_fspa()
    en = energy(fspa)
    gamma = 0.9
    env = VecEnv.of(paper_world(), fspa, en, "phi", energy_world=en.J, gamma=gamma,
                    phi_g=phi_g, phi_end="zero")
    env.reset(200)
    phi0 = env.phi.copy()
    total = np.zeros(200)
    for t in range(env.horizon):
        _, r, _, _ = env.step(env.sample_actions())
        total += gamma ** t * r[:, 0]
    np.testing.assert_allclose(total, -phi0, rtol=0, atol=1e-9)


def test_go_progress_and_energy_world() -> None:
    """g of phi_g="go" on the paper FSPA: from q_0 the downhill exits need go(s1) or go(s2)
    (or both), so g = max of their normalized go values; Jw's None counts as 1 + max."""
    fspa = paper_fspa()
    en = energy(fspa)
    ew = dict(en.J)
    fs = FspaTables(fspa, en, ew, RewardParams(), 0.5, 8.0)
    assert fs.Jw[fspa.trap] == 4.0
    k = {p: j for j, p in enumerate(fspa.predicates)}
    vals = np.zeros((3, len(k)))
    vals[:, k["go(s1)"]] = [-6.5, 0.5, -1.5]
    vals[:, k["go(s2)"]] = [-4.5, -7.5, -0.5]
    g = fs.progress(np.zeros(3, dtype=np.int64), vals)
    np.testing.assert_allclose(g, [1 - 5 / 8, 1.0, 1 - 1 / 8], atol=1e-12)
    # in q_10 (both on s3) the only way down is do(s3): nothing left to reach, g = 1
    assert fs.progress(np.array([10]), vals[:1])[0] == 1.0
    # the final state has no way down
    assert fs.progress(np.array([fspa.finals[0]]), vals[:1])[0] == 0.0


def test_robustness_term_is_paid_once_clipped_and_scaled() -> None:
    fspa = paper_fspa()
    world = paper_world()
    env = VecEnv.of(world, fspa, energy(fspa), "robustness", robustness_scale=0.5,
                    robustness_clip=0.6)
    env.reset(50)
    got = np.zeros(50)
    paid = np.zeros(50, dtype=int)
    for _ in range(world.horizon):
        _, r, done, _ = env.step(env.sample_actions())
        assert (r[~done] == 0).all()
        got += r[:, 0]
        paid += done
    assert (paid == 1).all()
    assert (np.abs(got) <= 0.3 + 1e-12).all() and (got == -0.3).any()
