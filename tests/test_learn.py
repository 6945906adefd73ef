"""tltlc.learn: configuration, GAPS against a naive reference, seeds, checkpoints and resume,
deployment-mode evaluation on hand-built policy graphs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import tltlc
from tests.oracles.naive_gaps import naive_gaps
from tltlc.errors import ArtifactError, TltlcError
from tltlc.game.env import Episode, VecEnv
from tltlc.learn import ConfigError, TrainConfig, TrainingInterrupted, load_config
from tltlc.learn import train as train_module
from tltlc.learn.algos.gaps import Gaps
from tltlc.learn.config import field_doc
from tltlc.learn.evaluate import evaluate
from tltlc.learn.groups import resolve_lambda
from tltlc.learn.learner import make_learner
from tltlc.learn.reports import format_reports, wilson
from tltlc.learn.rng import generator, seed_sequences
from tltlc.learn.runs import load_game, read_checkpoint, run_metadata, write_run_files
from tltlc.learn.train import train
from tltlc.product.plan import plan
from tltlc.world.load import load_world

ROOT = Path(__file__).resolve().parents[1]
PAPER_SPEC = str(ROOT / "specs" / "paper" / "spec.tltl")
PAPER_WORLD = str(ROOT / "specs" / "paper" / "world.yaml")

CORRIDOR = """\
format: tltlc.world
version: 1
name: corridor
graph: {grid: {rows: 1, cols: 5}}
requests: {s1: {at: [0]}}
agents:
  r1: {start: 3, services: [s1]}
horizon: 12
"""


def paper(**kw) -> TrainConfig:
    """The paper example with the paper's learner (GAPS, M = 10, original+rho+J) unless
    ``kw`` says otherwise."""
    base = dict(spec=PAPER_SPEC, world=PAPER_WORLD, checkpoint_every=0, algo="gaps",
                reward="original+rho+J", memory=10, observation="vertex",
                gaps_step_cost=0.0, gaps_baseline="none")   # (preset: paper)
    if kw.get("algo") == "ppo":  # the default recipe
        del base["reward"], base["memory"], base["observation"]
        del base["gaps_step_cost"], base["gaps_baseline"]
    base.update(kw)
    return TrainConfig.of(**base)


@pytest.fixture
def corridor(tmp_path: Path) -> TrainConfig:
    (tmp_path / "world.yaml").write_text(CORRIDOR)
    (tmp_path / "spec.tltl").write_text("spec F do(s1)\n")
    return TrainConfig.of(spec=str(tmp_path / "spec.tltl"), world=str(tmp_path / "world.yaml"),
                       reward="original", checkpoint_every=0, algo="gaps", memory=10,
                       observation="vertex")


def interrupted_at(cfg: TrainConfig, run: Path, episode: int, **kw) -> TrainingInterrupted:
    """Train ``cfg`` into ``run`` with Ctrl-C (a KeyboardInterrupt from ``on_episode``) at
    the first boundary at or after ``episode``; returns the TrainingInterrupted raised."""

    def stop(e: int) -> None:
        if e >= episode:
            raise KeyboardInterrupt

    with pytest.raises(TrainingInterrupted) as info:
        train(cfg, run, progress=False, on_episode=stop, **kw)
    return info.value


def npz(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def assert_same_arrays(a: dict, b: dict) -> None:
    assert sorted(a) == sorted(b)
    for k in a:
        assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, k
        assert a[k].tobytes() == b[k].tobytes(), k


# ------------------------------------------------------------------------- config


def test_every_config_field_is_documented():
    from tltlc.learn.config import settings

    for name in settings():
        assert len(field_doc(name)) > 10, name


def test_config_from_yaml_and_flags(tmp_path: Path):
    (tmp_path / "w.yaml").write_text(CORRIDOR)
    (tmp_path / "s.tltl").write_text("spec F do(s1)\n")
    cfg_file = tmp_path / "sub" / "train.yaml"
    cfg_file.parent.mkdir()
    cfg_file.write_text("spec: ../s.tltl\nworld: ../w.yaml\nalgo: gaps\nepisodes: 30\n"
                        "alpha: 1\n")
    cfg = load_config(cfg_file, {"episodes": 7, "seeds": None})
    assert cfg.algo == "gaps" and cfg.run.episodes == 7 and cfg.run.seeds == 1
    assert cfg.learner.alpha == 1.0 and isinstance(cfg.learner.alpha, float)
    assert cfg.inputs.spec == str((tmp_path / "s.tltl").resolve())   # relative to the YAML file
    assert cfg.inputs.world == str((tmp_path / "w.yaml").resolve())


def test_a_foreign_setting_at_its_default_value_is_accepted(tmp_path: Path):
    """A full dump of a configuration (every key, most at their defaults) stays loadable
    for any learner: only a value the learner would ignore is refused."""
    path = tmp_path / "c.yaml"
    defaults = TrainConfig.of(spec="s", world="w").to_json()
    path.write_text(f"spec: a\nworld: b\nalgo: qlearning\nalpha: {defaults['alpha']}\n"
                    f"ppo_lr: {defaults['ppo_lr']}\n")
    assert load_config(path).algo == "qlearning"


@pytest.mark.parametrize(("text", "key", "line", "words"), [
    ("spec: a\nworld: b\nepisodez: 3\n", "episodez", 3, "did you mean 'episodes'"),
    ("spec: a\nworld: b\nepisodes: many\n", "episodes", 3, "expected an integer"),
    ("spec: a\nworld: b\nepisodes: true\n", "episodes", 3, "expected an integer"),
    ("spec: a\nworld: b\nalgo: sarsa\n", "algo", 3, "unknown learner"),
    ("spec: a\nworld: b\ngamma: 1.5\n", "gamma", 3, "(0, 1]"),
    ("spec: a\nworld: b\nreward: original+foo\n", "reward", 3, "unknown reward term"),
    ("spec: a\nworld: b\nseeds: 2\nseeds: 3\n", "seeds", 4, "given twice"),
    ("spec: a\nworld: b\nseeds: [1, 2]\n", "seeds", 3, "single value"),
    ("world: b\n", "spec", None, "required"),
    # a setting the chosen learner would ignore (issue 13: refused, not silently dropped)
    ("spec: a\nworld: b\nalgo: qlearning\nalpha: 1\n", "alpha", 4, "applies to gaps"),
    ("spec: a\nworld: b\nalgo: gaps\nppo_lr: 0.5\n", "ppo_lr", 4, "applies to ppo"),
    ("spec: a\nworld: b\nppo_lambda: 0.5\nalgo: qlearning\n", "ppo_lambda", 3,
     "would ignore it"),
])
def test_config_errors_name_file_line_and_key(tmp_path: Path, text, key, line, words):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    err = info.value
    assert isinstance(err, TltlcError) and err.exit_code == 2
    assert err.key == key and err.path == str(path) and err.line == line
    assert words in err.render() and err.render().startswith(str(path))


def test_config_file_must_be_a_mapping(tmp_path: Path):
    path = tmp_path / "bad.yaml"
    path.write_text("- spec\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_config(path)
    path.write_text("spec: [unclosed\n")
    with pytest.raises(ConfigError, match="invalid YAML"):
        load_config(path)
    with pytest.raises(ConfigError, match="no such"):
        load_config(tmp_path / "missing.yaml")


def test_flag_errors():
    with pytest.raises(ConfigError, match="tau: must be > 0"):
        load_config(None, {"spec": "a", "world": "b", "tau": 0.0})
    with pytest.raises(ConfigError, match="unknown setting"):
        load_config(None, {"spec": "a", "world": "b", "lr": 0.1})


# ------------------------------------------------------------------ GAPS itself


def reference_gaps(cfg: TrainConfig) -> list[dict[str, np.ndarray]]:
    """The step-by-step GAPS oracle (tests/oracles/naive_gaps.py: one seed, one agent at a
    time, Python loops, on the naive environment) with ``cfg``'s settings and tltlc's
    per-seed random generators. Returns ``{"theta_action", "theta_node"}`` per seed."""
    game = load_game(cfg)
    params, _ = naive_gaps(game.world, game.fspa, game.energy, game.energy_world, cfg.reward.terms,
                           seeds=cfg.seed_list, episodes=cfg.run.episodes,
                           memory=cfg.graph.memory, tau=cfg.graph.tau,
                           alpha=cfg.learner.alpha, gamma=cfg.learner.gamma, C=cfg.reward.C,
                           step_cost=cfg.learner.step_cost, baseline=cfg.learner.baseline,
                           lam=resolve_lambda(cfg).learner.lam,   # (as train resolves it)
                           kappa=cfg.reward.kappa, phi_g=cfg.reward.phi_g,
                           phi_end=cfg.reward.phi_end,
                           rng=lambda s: generator(seed_sequences(s)[0]))
    return params


def test_gaps_equals_a_naive_step_by_step_reference(tmp_path: Path):
    cfg = paper(seeds=3, seed=5, episodes=6, alpha=0.5, tau=0.7, gamma=0.9, memory=3)
    train(cfg, tmp_path / "run", progress=False)
    got = npz(tmp_path / "run" / "policy.npz")
    want = reference_gaps(cfg)
    assert len(want) == cfg.run.seeds
    for s, w in enumerate(want):
        np.testing.assert_allclose(got["theta_action"][s], w["theta_action"], rtol=1e-10,
                                   atol=1e-12)
        np.testing.assert_allclose(got["theta_node"][s], w["theta_node"], rtol=1e-10,
                                   atol=1e-12)
    assert np.abs(got["theta_node"]).max() > 0.01  # the nodes did learn something


@pytest.mark.parametrize("extra", [{"gaps_step_cost": 0.3},
                                   {"gaps_lambda": 0.6, "gaps_baseline": "mean"},
                                   {"gaps_baseline": "mean"},
                                   {"gaps_baseline": "observation", "gaps_step_cost": 0.5},
                                   {"gaps_step_cost": 0.2, "gaps_baseline": "mean",
                                    "observation": "vertex+services"}])
def test_gaps_with_a_step_cost_and_a_baseline_equals_the_naive_reference(tmp_path: Path,
                                                                          extra):
    # 26 episodes: the running mean's first 20 (a plain mean), then its exponential part
    cfg = paper(seeds=2, seed=3, episodes=26, alpha=0.5, tau=0.8, gamma=0.95, memory=2,
                **extra)
    if "observation" in extra:   # the naive environment observes the vertex only
        cfg = cfg.replace(observation="vertex")
    train(cfg, tmp_path / "run", progress=False)
    got = npz(tmp_path / "run" / "policy.npz")
    want = reference_gaps(cfg)
    for s, w in enumerate(want):
        np.testing.assert_allclose(got["theta_action"][s], w["theta_action"], rtol=1e-8,
                                   atol=1e-10)   # G_t, then gamma^t: other roundings
        np.testing.assert_allclose(got["theta_node"][s], w["theta_node"], rtol=1e-8,
                                   atol=1e-10)   # G_t, then gamma^t: other roundings
    plain = reference_gaps(cfg.replace(gaps_step_cost=0.0, gaps_baseline="none",
                                       gaps_lambda=1.0))
    assert max(np.abs(np.nan_to_num(p["theta_action"] - w["theta_action"])).max()
               for p, w in zip(plain, want, strict=True)) > 1e-3   # the settings change the step


def test_the_update_of_a_few_columns_equals_the_update_of_all():
    # late in an episode most seeds are over and only their columns are updated
    from tltlc.learn.algos.gaps import _add

    rng = np.random.default_rng(1)
    theta = rng.random((40, 7))
    rows = rng.choice(40, 6, replace=False)
    weights = rng.random((7, 6))
    choice = rng.integers(0, 7, 6)
    cw = np.array([0.3, 0.0, 0.0, 0.2, 0.0, 0.0])
    live = np.flatnonzero(cw)
    every, few = theta.copy(), theta.copy()
    _add(every, rows, weights, weights.sum(0), choice, cw, np.arange(6))
    _add(few, rows[live], weights[:, live], weights.sum(0)[live], choice[live], cw[live])
    assert every.tobytes() == few.tobytes()
    want = theta.copy()
    for j in live:
        want[rows[j]] += cw[j] * (np.eye(7)[choice[j]] - weights[:, j] / weights[:, j].sum())
    np.testing.assert_allclose(every, want, rtol=1e-14)


def test_computing_only_the_live_columns_changes_nothing(tmp_path: Path, monkeypatch):
    from tltlc.learn.algos import gaps

    # starting on s1, episodes end at very different times: within one episode the steps
    # switch from all columns to the live ones
    (tmp_path / "world.yaml").write_text(CORRIDOR.replace("start: 3", "start: 0"))
    (tmp_path / "spec.tltl").write_text("spec F do(s1)\n")
    cfg = TrainConfig.of(spec=str(tmp_path / "spec.tltl"), world=str(tmp_path / "world.yaml"),
                      reward="original", checkpoint_every=0, seeds=10, episodes=20,
                      alpha=0.5, memory=3, algo="gaps")
    out = {}
    for name, share in (("never", 0.0), ("mixed", 0.5), ("always", 2.0)):
        monkeypatch.setattr(gaps, "COMPACT_BELOW", share)
        train(cfg, tmp_path / name, progress=False)
        out[name] = npz(tmp_path / name / "policy.npz"), npz(tmp_path / name / "curves.npz")
    for name in ("mixed", "always"):
        for a, b in zip(out["never"], out[name], strict=True):
            assert_same_arrays(a, b)
    length = out["never"][1]["length"]
    assert ((np.sort(length, axis=1)[:, 4] < np.sort(length, axis=1)[:, -1]) &
            (np.sort(length, axis=1)[:, 4] > 1)).any()   # a mixed episode happened


def test_parameters_start_at_zero_and_missing_actions_are_minus_inf():
    g = Gaps(2, 2, 3, 4, np.array([5, 3]), 7, tau=1.0, alpha=0.1, gamma=0.9)
    arr = g.arrays()
    assert arr["theta_action"].shape == (2, 2, 3, 4, 5)
    assert arr["theta_node"].shape == (2, 2, 3, 4, 3)
    assert (arr["theta_node"] == 0).all()
    assert (arr["theta_action"][:, 0] == 0).all()
    assert (arr["theta_action"][:, 1, ..., :3] == 0).all()
    assert np.isneginf(arr["theta_action"][:, 1, ..., 3:]).all()


@pytest.mark.parametrize("algo", ["gaps", "qlearning", "ppo"])
def test_learners_learn_an_easy_task(corridor: TrainConfig, tmp_path: Path, algo: str):
    E = 152 if algo == "ppo" else 150   # ppo: a multiple of its batch
    cfg = corridor.replace(algo=algo, seeds=10, episodes=E, alpha=0.5,
                              memory=2, q_alpha=0.5, ppo_lr=0.1)   # large steps: quick
    if algo == "ppo":   # PPO with the default recipe's observation (services and clock)
        cfg = cfg.replace(observation=TrainConfig.of(spec="s", world="w").observation.terms)
    train(cfg, tmp_path / algo, progress=False)
    curves = npz(tmp_path / algo / "curves.npz")
    assert curves["outcome"].shape == (E, 10)
    first, last = (curves["outcome"][:30] == 1).mean(), (curves["outcome"][-30:] == 1).mean()
    assert last > max(0.5, first)
    report = evaluate(tmp_path / algo, episodes=10)
    assert report["greedy_success_rate"]["value"] >= 0.8
    assert report["optimal_makespan"] == 4


# ------------------------------------------------------------------------ seeds


@pytest.mark.parametrize("algo", ["gaps", "qlearning", "ppo"])
def test_a_seed_alone_equals_the_same_seed_in_a_batch(tmp_path: Path, algo: str):
    alone = paper(algo=algo, seeds=1, seed=7, episodes=16, alpha=0.3)
    batch = paper(algo=algo, seeds=20, seed=0, episodes=16, alpha=0.3)
    train(alone, tmp_path / "alone", progress=False)
    train(batch, tmp_path / "batch", progress=False)
    a, b = npz(tmp_path / "alone" / "policy.npz"), npz(tmp_path / "batch" / "policy.npz")
    keys = ["q"] if algo == "qlearning" else ["theta_action", "theta_node"]
    for k in keys:
        assert a[k][0].tobytes() == b[k][7].tobytes()
        if b[k].shape[-1] > 1:   # (one memory node: theta_node is 0 for every seed)
            assert not np.array_equal(b[k][7], b[k][8])   # seeds differ
    ca, cb = npz(tmp_path / "alone" / "curves.npz"), npz(tmp_path / "batch" / "curves.npz")
    for k in ("outcome", "length", "last_q"):
        assert ca[k][:, 0].tobytes() == cb[k][:, 7].tobytes()
    assert list(b["seeds"]) == list(range(20)) and list(a["seeds"]) == [7]


@pytest.mark.parametrize("algo", ["gaps", "qlearning", "ppo"])
def test_a_run_is_the_prefix_of_a_longer_run(tmp_path: Path, algo: str):
    """Schedules are in absolute episodes (PPO's anneal over ``ppo_anneal`` episodes, not
    over the run): E episodes are the first E of a 2E-episode run with the same settings.
    PPO anneals over 48 episodes here, past the short run's end and inside the long
    run's, so a schedule stretched over ``episodes`` would differ from the first update."""
    extra = {"ppo_anneal": 48, "ppo_select_every": 2} if algo == "ppo" else {}
    short = paper(algo=algo, seeds=6, episodes=32, alpha=0.3, **extra)
    long = paper(algo=algo, seeds=6, episodes=64, alpha=0.3, **extra)
    train(short, tmp_path / "short", progress=False)
    train(long, tmp_path / "long", progress=False)
    cs, cl = npz(tmp_path / "short" / "curves.npz"), npz(tmp_path / "long" / "curves.npz")
    for k in ("outcome", "length", "last_q"):
        assert cs[k].shape[0] == 32 and cl[k].shape[0] == 64
        assert cs[k].tobytes() == cl[k][:32].tobytes(), k
    assert len(np.unique(cl["last_q"])) > 1   # the episodes did differ from each other


@pytest.mark.parametrize("algo", ["gaps", "qlearning", "ppo"])
def test_worker_processes_give_the_same_run(tmp_path: Path, algo: str):
    """Seed ranges trained in 2 or 3 worker processes: the same files, bit for bit."""
    cfg = paper(algo=algo, seeds=7, episodes=24, checkpoint_every=8)
    one = train(cfg, tmp_path / "one", progress=False, workers=1)
    assert one.workers == 1
    for w in (2, 3):
        many = train(cfg, tmp_path / f"w{w}", progress=False, workers=w)
        assert many.workers == w and many.agent_steps == one.agent_steps
        for name in ("policy.npz", "curves.npz", "checkpoint.npz"):
            assert_same_arrays(npz(tmp_path / "one" / name), npz(tmp_path / f"w{w}" / name))


def test_workers_interrupt_and_resume(tmp_path: Path):
    """Ctrl-C between the workers' chunks writes one checkpoint; resuming it with another
    number of workers ends with the uninterrupted run's files."""
    cfg = paper(seeds=5, episodes=120, checkpoint_every=0)
    train(cfg, tmp_path / "full", progress=False, workers=1)

    run = tmp_path / "cut"
    cut = interrupted_at(cfg, run, 50, workers=2)
    assert cut.episode == 50 and cut.exit_code == 130
    assert read_checkpoint(run / "checkpoint.npz").episode == 50
    train(cfg, run, resume=True, progress=False, workers=3)
    for name in ("policy.npz", "curves.npz"):
        assert_same_arrays(npz(tmp_path / "full" / name), npz(run / name))


def test_a_killed_worker_is_an_error_not_a_hang(tmp_path: Path):
    """SIGKILL one worker process mid-run: the driver reports it (TltlcError) at the next
    chunk instead of waiting for it, and stops the other worker."""
    import multiprocessing
    import os
    import signal
    import time

    cfg = paper(seeds=4, episodes=200, checkpoint_every=0)
    killed: list[int] = []

    def kill_one(e: int) -> None:
        if not killed:
            child = multiprocessing.active_children()[0]
            killed.append(child.pid or 0)
            os.kill(child.pid or 0, signal.SIGKILL)

    t0 = time.perf_counter()
    with pytest.raises(TltlcError, match="worker process died"):
        train(cfg, tmp_path / "run", progress=False, on_episode=kill_one, workers=2)
    assert killed and time.perf_counter() - t0 < 60
    assert not [c for c in multiprocessing.active_children() if c.is_alive()]


# ---------------------------------------------------------- checkpoints and resume


# GAPS's defaults (the mean baseline's state, lambda 0 with togo), the observation baseline
DEFAULTS = {"gaps_step_cost": 1.0, "gaps_baseline": "mean", "reward": "original+togo",
            "observation": "vertex+services", "memory": 2}


@pytest.mark.parametrize(("algo", "extra"), [
    ("gaps", {}), ("qlearning", {}), ("gaps", DEFAULTS),
    ("gaps", {**DEFAULTS, "gaps_baseline": "observation"})])
def test_resume_after_an_interrupt_is_bit_identical(tmp_path: Path, algo: str, extra: dict):
    cfg = paper(algo=algo, seeds=4, episodes=40, checkpoint_every=7, alpha=0.2, **extra)
    full = train(cfg, tmp_path / "full", progress=False)
    assert full.episodes == 40 and full.resumed_from is None

    run = tmp_path / "cut"
    cut = interrupted_at(cfg, run, 19)
    assert cut.exit_code == 130 and cut.episode == 19
    ck = read_checkpoint(run / "checkpoint.npz")
    assert ck.episode == 19 and len(ck.rng_states) == 4
    assert ck.rng_states[0]["bit_generator"] == "PCG64"
    assert ck.curves["outcome"].shape == (19, 4)
    assert not (run / "policy.npz").exists()

    resumed = train(cfg, run, resume=True, progress=False)
    assert resumed.resumed_from == 19 and resumed.episodes == 40
    for name in ("policy.npz", "curves.npz"):
        assert_same_arrays(npz(tmp_path / "full" / name), npz(run / name))


def test_ppo_resume_after_an_interrupt_is_bit_identical(tmp_path: Path):
    """PPO trains in batches of ppo_batch episodes: checkpoints and interrupts fall on the
    batch boundaries; its Adam moments and update counter travel in the checkpoint."""
    cfg = paper(algo="ppo", seeds=3, episodes=32, checkpoint_every=8, ppo_batch=4,
                ppo_anneal=32)   # the schedule ends with the run: tau reaches ppo_tau_end
    train(cfg, tmp_path / "full", progress=False)

    def stop_at_20(e: int) -> None:
        assert e % 4 == 0
        if e == 20:
            raise KeyboardInterrupt

    run = tmp_path / "cut"
    with pytest.raises(TrainingInterrupted) as info:
        train(cfg, run, progress=False, on_episode=stop_at_20)
    assert info.value.episode == 20
    ck = read_checkpoint(run / "checkpoint.npz")
    assert int(ck.params["updates_done"][0]) == 5
    assert np.abs(ck.params["rows_adam_v_a"]).max() > 0
    train(cfg, run, resume=True, progress=False)
    for name in ("policy.npz", "curves.npz"):
        assert_same_arrays(npz(tmp_path / "full" / name), npz(run / name))
    pol = npz(run / "policy.npz")
    assert "adam_m_a" not in pol and float(pol["tau"]) == pytest.approx(cfg.learner.tau_end)


def test_ppo_episodes_must_be_a_multiple_of_the_batch():
    with pytest.raises(ConfigError, match="multiple of ppo_batch"):
        load_config(None, dict(spec=PAPER_SPEC, world=PAPER_WORLD, algo="ppo", episodes=10,
                               ppo_batch=4))


def test_an_interrupt_inside_an_episode_keeps_a_consistent_checkpoint(tmp_path: Path,
                                                                     monkeypatch):
    cfg = paper(seeds=3, episodes=20, checkpoint_every=5, alpha=0.2)
    train(cfg, tmp_path / "full", progress=False)
    armed = {"on": False, "steps": 0}
    step = VecEnv.step

    def arm(e: int) -> None:
        armed["on"] = e == 11

    def flaky(self, actions, **kw):
        if armed["on"]:
            armed["steps"] += 1
            if armed["steps"] == 17:  # in the middle of the rollout of episode 12
                raise KeyboardInterrupt
        return step(self, actions, **kw)

    monkeypatch.setattr(VecEnv, "step", flaky)
    run = tmp_path / "cut"
    with pytest.raises(TrainingInterrupted) as info:
        train(cfg, run, progress=False, on_episode=arm)
    assert info.value.episode == 11  # the boundary before the interrupted episode
    assert read_checkpoint(run / "checkpoint.npz").episode == 11
    monkeypatch.setattr(VecEnv, "step", step)
    train(cfg, run, resume=True, progress=False)
    for name in ("policy.npz", "curves.npz"):
        assert_same_arrays(npz(tmp_path / "full" / name), npz(run / name))


def test_ctrl_c_stops_at_the_end_of_the_episode(tmp_path: Path):
    import os
    import signal

    cfg = paper(seeds=2, episodes=10)
    full = tmp_path / "full"
    train(cfg, full, progress=False)

    def ctrl_c(e: int) -> None:
        if e == 4:
            os.kill(os.getpid(), signal.SIGINT)   # what Ctrl-C sends

    run = tmp_path / "cut"
    before = signal.getsignal(signal.SIGINT)  # SIG_IGN when started in the background
    with pytest.raises(TrainingInterrupted) as info:
        train(cfg, run, progress=False, on_episode=ctrl_c)
    assert info.value.episode == 4 and info.value.checkpoint == run / "checkpoint.npz"
    assert "interrupted after episode 4 of 10" in str(info.value)
    assert signal.getsignal(signal.SIGINT) is before  # restored
    train(cfg, run, resume=True, progress=False)
    assert_same_arrays(npz(full / "policy.npz"), npz(run / "policy.npz"))


def test_run_folder_contents_and_guards(tmp_path: Path):
    cfg = paper(seeds=2, episodes=3)
    run = tmp_path / "run"
    result = train(cfg, run, progress=False)
    meta = json.loads((run / "config.json").read_text())
    assert meta["format"] == "tltlc.run" and meta["config"]["episodes"] == 3
    # the inputs' paths are relative to the run folder (tests/test_portable_cli.py)
    assert (run / meta["config"]["spec"]).resolve() == Path(PAPER_SPEC).resolve()
    assert meta["tltlc_version"] == tltlc.__version__
    assert meta["numpy_version"] == np.__version__
    assert set(meta["sha256"]) == {"spec", "world", "fspa"}
    assert all(len(v) == 64 for v in meta["sha256"].values())
    pol = npz(run / "policy.npz")
    assert pol["theta_action"].shape == (2, 2, 10, 25, 7)
    assert pol["theta_node"].shape == (2, 2, 10, 25, 10)
    assert list(pol["agents"]) == ["r1", "r2"]
    curves = npz(run / "curves.npz")
    assert set(curves["outcome"].ravel()) <= {-1, 0, 1}
    assert ((curves["length"] >= 1) & (curves["length"] <= 50)).all()
    assert set(result.summary()) >= {"agent_steps_per_second", "episodes_per_second"}
    with pytest.raises(ArtifactError, match="already holds a training run"):
        train(cfg, run, progress=False)
    with pytest.raises(ArtifactError, match="another configuration.*alpha"):
        train(cfg.replace(alpha=0.5), run, resume=True, progress=False)
    with pytest.raises(ArtifactError, match="no checkpoint"):
        (tmp_path / "empty").mkdir()
        (tmp_path / "empty" / "config.json").write_text((run / "config.json").read_text())
        train(cfg, tmp_path / "empty", resume=True, progress=False)


def test_train_main_resumes_from_the_runs_own_config(tmp_path: Path):
    cfg = paper(seeds=2, episodes=6, checkpoint_every=2)
    run = tmp_path / "run"

    interrupted_at(cfg, run, 3)
    result = train_module.train_main(out=str(run), resume=True, progress=False)
    assert result.episodes == 6 and result.resumed_from == 3


# ------------------------------------------------------------------- evaluation


def plan_policy(cfg: TrainConfig, *, serve: bool = True) -> dict[str, np.ndarray]:
    """Policy graphs that follow the planner's optimal plan: node t is the step counter
    (node t -> t + 1 whatever the observation), and node t takes the plan's action t.
    With ``serve=False`` every agent always stays."""
    world = load_world(cfg.inputs.world)
    game = load_game(cfg)
    p = plan(world, game.fspa)
    n, M, V = len(world.agents), cfg.graph.memory, world.graph.num_vertices
    A = int(game.num_actions.max())
    D = world.graph.max_degree
    ta = np.zeros((cfg.run.seeds, n, M, V, A))
    tn = np.zeros((cfg.run.seeds, n, M, V, M))
    assert p.makespan is not None and p.makespan <= M
    for i, ag in enumerate(p.agents):
        for t in range(p.makespan):
            here, nxt = ag.steps[t], ag.steps[t + 1]
            if nxt.service is not None:
                req = world.request_index(nxt.service)
                a = D + 1 + world.agents[i].services.index(req)
            elif nxt.vertex != here.vertex:
                a = world.graph.neighbors[here.vertex].index(nxt.vertex)
            else:
                a = D
            ta[:, i, t, :, a if serve else D] = 20.0
            if t + 1 < M:
                tn[:, i, t, :, t + 1] = 20.0
    return {"theta_action": ta, "theta_node": tn}


@pytest.mark.parametrize(("serve", "rate"), [(True, 1.0), (False, 0.0)])
def test_evaluate_a_hand_built_policy_graph(tmp_path: Path, serve: bool, rate: float):
    cfg = train_module.resolve(paper(seeds=3, episodes=1))
    game = load_game(cfg)
    run = tmp_path / "run"
    write_run_files(run, run_metadata(cfg, game), plan_policy(cfg, serve=serve))
    report = evaluate(run, episodes=20)
    assert report["optimal_makespan"] == 10
    assert report["optimal_rate"]["value"] == rate
    assert report["greedy_success_rate"]["value"] == rate
    assert report["stochastic_success_rate"] == pytest.approx(rate)
    if serve:
        assert report["greedy_mean_steps_success"] == 10
        assert report["robustness"]["min"] > 0 and report["robustness"]["positive"] == 1.0
        lo, hi = report["optimal_rate"]["wilson95"]
        assert lo == pytest.approx(wilson(3, 3)[0]) and hi == 1.0
    else:
        assert report["greedy_mean_steps"] == 50 and report["robustness"]["max"] < 0
    on_disk = json.loads((run / "report.json").read_text())
    assert on_disk["optimal_rate"] == report["optimal_rate"]
    assert len(on_disk["per_seed"]) == 3


def test_greedy_rollout_matches_the_single_episode_api(tmp_path: Path):
    # train a little, then replay seed 1's greedy policy graph agent by agent
    cfg = paper(seeds=2, episodes=30, alpha=1.0)
    run = tmp_path / "run"
    train(cfg, run, progress=False)
    report = evaluate(run, episodes=0)
    pol = npz(run / "policy.npz")
    game = load_game(train_module.resolve(cfg))
    ep = Episode(game.world, game.fspa, game.energy, "original")
    ta, tn = pol["theta_action"][1], pol["theta_node"][1]
    node = [0, 0]

    def policy(i: int, o: int, t: int) -> int:
        if t > 0:
            node[i] = int(tn[i, node[i], o].argmax())
        return int(ta[i, node[i], o].argmax())

    traj = ep.run(policy)
    assert len(traj) - 1 == report["per_seed"][1]["greedy_steps"]
    assert game.final[traj[-1][2]] == report["per_seed"][1]["greedy_success"]
    assert report["stochastic_success_rate"] is None


def test_format_reports_side_by_side(tmp_path: Path):
    cfg = train_module.resolve(paper(seeds=2, episodes=1))
    game = load_game(cfg)
    for name, serve in (("good", True), ("idle", False)):
        write_run_files(tmp_path / name, run_metadata(cfg, game), plan_policy(cfg, serve=serve))
    reports = [evaluate(tmp_path / name, episodes=2) for name in ("good", "idle")]
    text = format_reports(reports)
    lines = text.splitlines()
    assert "good" in lines[0] and "idle" in lines[0]
    row = next(line for line in lines if line.startswith("optimal rate"))
    assert row.split()[-2:] == ["100.0%", "0.0%"]


def test_command_line_entry_points(tmp_path: Path, corridor: TrainConfig):
    from tltlc.learn.evaluate import evaluate_main

    cfg_file = tmp_path / "train.yaml"
    cfg_file.write_text(f"spec: {corridor.inputs.spec}\nworld: {corridor.inputs.world}\n"
                        "reward: original\nepisodes: 50\nmemory: 2\nalgo: gaps\n")
    result = train_module.train_main(str(cfg_file), str(tmp_path / "a"), progress=False,
                                     seeds=3, alpha=0.5, algo=None)
    assert result.config.run.seeds == 3 and result.config.learner.alpha == 0.5
    assert result.config.algo == "gaps" and result.episodes == 50
    reports, table = evaluate_main([str(tmp_path / "a")], episodes=3)
    assert reports[0]["seeds"] == 3 and (tmp_path / "a" / "report.json").exists()
    assert table.splitlines()[0].split() == ["a"]
    with pytest.raises(ConfigError, match="episodez"):
        cfg_file.write_text("episodez: 3\n")
        train_module.train_main(str(cfg_file), str(tmp_path / "b"), progress=False)


def test_wilson_interval():
    lo, hi = wilson(83, 100)
    # the roots of (p - 0.83)^2 = z^2 p (1 - p) / 100
    assert lo == pytest.approx(0.744520, abs=1e-6) and hi == pytest.approx(0.891064, abs=1e-6)
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0


def test_evaluate_refuses_changed_files(tmp_path: Path, corridor: TrainConfig):
    run = tmp_path / "run"
    train(corridor.replace(episodes=2), run, progress=False)
    Path(corridor.inputs.world).write_text(CORRIDOR.replace("horizon: 12", "horizon: 13"))
    with pytest.raises(ArtifactError, match="world file changed"):
        evaluate(run, episodes=1)


def test_learner_shapes_for_qlearning():
    cfg = train_module.resolve(paper(algo="qlearning", seeds=3, episodes=1))
    game = load_game(cfg)
    learner = make_learner(cfg, game.num_actions, game.world.graph.num_vertices,
                           game.world.horizon, game.final)
    assert learner.arrays()["q"].shape == (3, 2, 25, 7)


# ------------------------------------------------------------------------------ PPO


def _ppo_objective(theta, rows, choice, p_old, A, w, tau, clip, beta) -> float:
    """The per-seed PPO objective of docs/learning.md, one decision at a time."""
    total = 0.0
    for j in range(len(rows)):
        x = theta[rows[j]] / tau
        p = np.exp(x - x.max())
        p /= p.sum()
        ratio = p[choice[j]] / p_old[j]
        surr = min(ratio * A[j], float(np.clip(ratio, 1 - clip, 1 + clip)) * A[j])
        H = -sum(q * np.log(q) for q in p if q > 0)
        total += w[j] * (surr + beta * H)
    return total


@pytest.mark.parametrize("tau", [1.0, 0.6])
def test_ppo_gradient_equals_finite_differences(tau: float):
    from tltlc.learn.algos.ppo import _surrogate_gradient

    rng = np.random.default_rng(3)
    R, K, N = 6, 4, 40
    theta = rng.normal(size=(R, K))
    theta[5, 3] = -np.inf                        # an action the agent does not have
    rows = rng.integers(0, R, N)                 # rows repeat: the gradient adds up
    choice = rng.integers(0, K, N)
    choice[rows == 5] = rng.integers(0, 3, int((rows == 5).sum()))
    # old probabilities near the current ones, so that some ratios are clipped, some not
    x = theta[rows] / tau
    p = np.exp(x - x.max(axis=1, keepdims=True))
    p /= p.sum(axis=1, keepdims=True)
    p_old = p[np.arange(N), choice] * rng.uniform(0.7, 1.3, N)
    A = rng.normal(size=N)
    w = rng.uniform(0.5, 1.5, N) / N
    clip, beta = 0.2, 0.05
    got, shared = _surrogate_gradient(theta, rows, choice, p_old, A, w, tau, clip, beta)
    assert shared is None
    assert got[5, 3] == 0.0
    h = 1e-6
    for r in range(R):
        for k in range(K):
            if not np.isfinite(theta[r, k]):
                continue
            up, down = theta.copy(), theta.copy()
            up[r, k] += h
            down[r, k] -= h
            num = (_ppo_objective(up, rows, choice, p_old, A, w, tau, clip, beta)
                   - _ppo_objective(down, rows, choice, p_old, A, w, tau, clip, beta)) / (2 * h)
            assert got[r, k] == pytest.approx(num, abs=1e-6)
    ratio = p[np.arange(N), choice] / p_old
    assert ((ratio > 1 + clip) | (ratio < 1 - clip)).any() and \
        ((ratio < 1 + clip) & (ratio > 1 - clip)).any()   # both branches are exercised


def test_ppo_leave_one_out_baseline_and_normalization():
    """One update on recorded rewards, against the formulas of docs/learning.md: with
    all-equal copies the advantages vanish and nothing moves but the entropy term."""
    from tltlc.learn.algos.ppo import Ppo

    S, n, M, V, H, B = 2, 1, 2, 3, 4, 3
    ppo = Ppo(S, n, M, V, np.array([3]), H, batch=B, updates=10, tau=1.0, tau_end=1.0,
              lr=0.1, gamma=0.9, clip=0.2, epochs=1, entropy=0.0, entropy_end=0.0,
              step_cost=0.0)
    C = S * B * n
    ppo.rows_a[:] = ppo.col_base[None, :]          # every decision from row (node 0, obs 0)
    ppo.p_act[:] = 1.0
    ppo.z_act[:] = 3.0                             # uniform: P_old = 1/3
    ppo.act[:] = 0
    ppo.rows_n[:] = ppo.col_base[None, :]          # node choices: node 0 from (0, obs 0)
    ppo.p_node[:] = 1.0
    ppo.z_node[:] = float(M)
    ppo.node[:] = 0
    ppo.lengths[:] = H
    ppo.rew[:] = 0.0
    ppo.rew[H - 1] = 1.0                           # every copy of every seed: the same
    before = ppo.pg.theta_action.copy()
    ppo.update(H)
    np.testing.assert_allclose(ppo.pg.theta_action, before, atol=1e-12)  # rounding only
    # seed 0: copy 0 alone earns the reward -> its actions rise, the others' fall
    ppo.rew[:] = 0.0
    ppo.rew[H - 1, 0] = 1.0
    ppo.act[:, 1:B] = 1                            # the other copies chose action 1
    ppo.update(H)
    th = ppo.pg.theta_action
    assert th[0, 0] > 0 > th[0, 1]                 # seed 0, row 0: action 0 up, 1 down
    np.testing.assert_allclose(th[M * V], before[M * V], atol=1e-12)  # seed 1: no difference
    assert th[0, 0] - before[0, 0] > 0.05 and C == S * B * n


@pytest.mark.parametrize("damage", ["missing", "shape"])
def test_a_checkpoint_state_that_does_not_fit_is_a_one_line_error(damage: str):
    """Shard refuses learner state that lacks an array or has another shape (resume of a
    damaged or foreign checkpoint.npz) with an ArtifactError, not a traceback in load."""
    from tltlc.errors import ArtifactError
    from tltlc.learn.shards import Shard

    cfg = paper(algo="ppo", seeds=2, episodes=16)
    state = Shard(cfg, 0).learner.checkpoint_arrays()
    if damage == "missing":
        del state["mask_adam_m_a"], state["rows_adam_m_a"]
    else:
        state["mask_theta_action"] = state["mask_theta_action"][..., :-1]
    with pytest.raises(ArtifactError) as info:
        Shard(cfg, 0, state)
    assert "checkpoint.npz: the learner's" in info.value.message
    assert ("adam_m_a is missing" in info.value.message) == (damage == "missing")
