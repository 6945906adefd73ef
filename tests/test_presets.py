"""Presets (docs/learning.md, "Presets") and GAPS's settings of issue 28: ``preset: paper``
is the paper's GAPS (Sec. 5) under the file's and the flags' own settings, in train.yaml,
on the command line and in sweep files; GAPS's ``observation: auto`` has no clock."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from tltlc.cli import app
from tltlc.learn.config import ConfigError, TrainConfig, load_config, presets
from tltlc.learn.groups import resolve_observation
from tltlc.sweep.spec import load_sweep
from tltlc.world.load import load_world

ROOT = Path(__file__).resolve().parent.parent
SPEC = str(ROOT / "specs" / "paper" / "spec.tltl")
WORLD = str(ROOT / "specs" / "paper" / "world.yaml")

# the paper, Sec. 5, read by hand: "We set the discount factor gamma to 0.995, the learning
# step size alpha to 0.01, the constant C in Eqn. (1) to 1. The number of internal states of
# the policy graphs are chosen to be 10 ... Boltzmann exploration with a temperature
# parameter of 1"; the observation O_i = V_i (Sec. 4.1); none of our additions
PAPER = {"algo": "gaps", "gamma": 0.995, "alpha": 0.01, "C": 1.0, "memory": 10, "tau": 1.0,
         "observation": "vertex", "reward": "original+rho+J", "gaps_step_cost": 0.0,
         "gaps_baseline": "none", "gaps_lambda": 1.0}


def flat(cfg: TrainConfig) -> dict:
    return cfg.to_json()


def test_the_paper_preset_is_the_papers_settings():
    got = flat(load_config(None, {"spec": SPEC, "world": WORLD, "preset": "paper"}))
    assert {k: got[k] for k in PAPER} == PAPER
    # the rest as without the preset
    plain = flat(load_config(None, {"spec": SPEC, "world": WORLD, **PAPER}))
    assert got == plain
    assert presets()["paper"] == PAPER


def test_the_files_and_the_flags_settings_win_over_the_preset(tmp_path):
    f = tmp_path / "t.yaml"
    f.write_text("preset: paper\nreward: original\nmemory: 4\n")
    cfg = load_config(f, {"spec": SPEC, "world": WORLD, "memory": 2})
    assert (cfg.reward.terms, cfg.graph.memory, cfg.learner.alpha) == ("original", 2, 0.01)
    # a flag's preset with a file of settings: the file's settings still win
    g = tmp_path / "u.yaml"
    g.write_text("alpha: 0.5\n")
    cfg = load_config(g, {"spec": SPEC, "world": WORLD, "preset": "paper"})
    assert (cfg.learner.alpha, cfg.graph.memory) == (0.5, 10)


def test_preset_errors_name_the_line(tmp_path):
    f = tmp_path / "t.yaml"
    f.write_text("episodes: 10\npreset: papr\n")
    with pytest.raises(ConfigError) as e:
        load_config(f, {"spec": SPEC, "world": WORLD})
    assert e.value.line == 2 and "preset" in str(e.value)
    with pytest.raises(ConfigError, match="unknown preset 'nope'"):
        load_config(None, {"spec": SPEC, "world": WORLD, "preset": "nope"})
    f.write_text("algo: ppo\npreset: paper\n")
    with pytest.raises(ConfigError, match="preset paper is a configuration of gaps, not of "
                       "ppo") as e:
        load_config(f, {"spec": SPEC, "world": WORLD})
    assert e.value.line == 2


def test_the_command_line_takes_the_preset(tmp_path):
    out = tmp_path / "run"
    r = CliRunner().invoke(app, ["train", "--spec", SPEC, "--world", WORLD, "--preset",
                                 "paper", "--episodes", "3", "--seeds", "2", "--out",
                                 str(out), "--quiet"])
    assert r.exit_code == 0, r.output
    import json
    got = json.loads((out / "config.json").read_text())["config"]
    assert {k: got[k] for k in PAPER} == PAPER
    assert "preset" not in got   # the run records the settings, not their name
    bad = CliRunner().invoke(app, ["train", "--spec", SPEC, "--world", WORLD, "--preset",
                                   "nope", "--out", str(tmp_path / "x")])
    assert bad.exit_code == 2 and "unknown preset 'nope'" in bad.output


def test_a_sweep_configuration_takes_the_preset(tmp_path):
    def sweep_file(configs: list[str]) -> Path:
        p = tmp_path / "s.sweep.yaml"
        p.write_text("\n".join([
            "format: tltlc.sweep", "version: 1", "tasks:",
            f"  - {{name: paper, spec: {SPEC}, world: {WORLD}}}", "configs:", *configs,
            "seeds: {count: 2}", "episodes: 8", ""]))
        return p

    sw = load_sweep(sweep_file(["  a: {preset: paper}",
                                "  b: {preset: paper, reward: original}"]))
    a = flat(sw.train_config(sw.tasks[0], sw.configs[0]))
    b = flat(sw.train_config(sw.tasks[0], sw.configs[1]))
    assert {k: a[k] for k in PAPER} == PAPER
    assert b["reward"] == "original" and b["memory"] == 10
    with pytest.raises(ConfigError) as e:
        load_sweep(sweep_file(["  a: {preset: paper}", "  c: {preset: paper, algo: ppo}"]))
    assert "not of ppo" in str(e.value) and e.value.line == 7


def test_the_repositorys_gaps_paper_columns_are_the_preset():
    """Table 1's and the suite's paper columns are the preset, with the column's reward
    (they must not move when GAPS's defaults do)."""
    for name in ("table1.sweep.yaml", "suite.sweep.yaml"):
        doc = yaml.safe_load((ROOT / "experiments" / name).read_text())
        for conf, settings in doc["configs"].items():
            if not conf.startswith("gaps-original") and conf != "gaps-paper":
                continue
            sw = load_sweep(ROOT / "experiments" / name)
            c = next(c for c in sw.configs if c.name == conf)
            got = flat(sw.train_config(sw.tasks[0], c))
            want = {**PAPER, "reward": settings.get("reward", PAPER["reward"])}
            assert {k: got[k] for k in PAPER} == want, (name, conf)


def test_gaps_observes_no_clock_under_auto():
    world = load_world(WORLD)
    gaps = resolve_observation(TrainConfig.of(spec=SPEC, world=WORLD, algo="gaps"), world)
    ppo = resolve_observation(TrainConfig.of(spec=SPEC, world=WORLD), world)
    assert gaps.observation.terms == "vertex+services"
    assert ppo.observation.terms == "vertex+services+clock"


def test_gaps_resolves_togo_dead_auto_to_local():
    from tltlc.learn.groups import resolve_togo
    from tltlc.learn.runs import load_game

    gaps = TrainConfig.of(spec=SPEC, world=WORLD, algo="gaps")
    game = load_game(gaps)
    assert resolve_togo(gaps, game).reward.togo_dead == "local"
    assert resolve_togo(TrainConfig.of(spec=SPEC, world=WORLD), game).reward.togo_dead == \
        "start"   # PPO with the exact table, as before
    given = TrainConfig.of(spec=SPEC, world=WORLD, algo="gaps", togo_dead="start")
    assert resolve_togo(given, game).reward.togo_dead == "start"


def test_gaps_lambda_unset_follows_the_reward():
    from tltlc.learn.groups import resolve_lambda

    def lam(**kw) -> float:
        return resolve_lambda(TrainConfig.of(spec=SPEC, world=WORLD, algo="gaps",
                                             **kw)).learner.lam

    assert lam(togo="exact") == 0.0             # the potential is the critic
    assert lam(togo="bound") == 0.5             # as PPO's BOUND_LAMBDA
    assert lam(reward="original+rho+J") == 1.0  # no potential: the Monte-Carlo return
    assert lam(gaps_lambda=0.7) == 0.7


def test_gaps_step_cost_unset_follows_the_reward():
    from tltlc.learn.algos.gaps import STEP_COST
    from tltlc.learn.groups import resolve_lambda

    def cost(**kw) -> float:
        cfg = TrainConfig.of(spec=SPEC, world=WORLD, algo="gaps", **kw)
        got = resolve_lambda(cfg).learner.step_cost
        assert cfg.algorithm.step_cost(cfg) == got   # the env's, before resolving
        return got

    assert cost() == STEP_COST == 1.0
    assert cost(reward="original+rho+J") == 0.0   # the trap must not pay
    assert cost(gaps_step_cost=0.3) == 0.3
