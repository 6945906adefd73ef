"""``tltlc sweep`` with the local executor (issue 14): the sweep file and its errors, grid
expansion, run folders byte-identical to ``train()`` and between shard counts, reuse,
Ctrl-C and --resume, the summary, and the command line's one-line errors."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from tltlc.cli import app
from tltlc.learn.config import ConfigError
from tltlc.learn.train import train
from tltlc.sweep import driver
from tltlc.sweep.driver import sweep
from tltlc.sweep.spec import load_sweep

ROOT = Path(__file__).resolve().parent.parent
SUITE = ROOT / "specs" / "suite"
GAPS = "{algo: gaps, memory: 10, reward: original+rho+J, observation: vertex, preset: paper}"


def sweep_text(tasks=("disjunction", "paper"), configs=None, shards: int | None = 2,
               seeds: int = 4, episodes: int = 64, extra: str = "") -> str:
    configs = configs or {"ppo-default": "{}", "gaps-paper": GAPS}
    lines = ["format: tltlc.sweep", "version: 1", "tasks:"]
    lines += [f"  - {{name: {t}, spec: {SUITE / t / 'spec.tltl'}, "
              f"world: {SUITE / t / 'world.yaml'}}}" for t in tasks]
    lines += ["configs:"] + [f"  {k}: {v}" for k, v in configs.items()]
    lines += [f"seeds: {{count: {seeds}}}", f"episodes: {episodes}",
              "evaluate: {episodes: 8}"]
    if shards is not None:
        lines.append(f"shards: {shards}")
    return "\n".join(lines) + "\n" + extra


def write(tmp: Path, text: str, name: str = "s.sweep.yaml") -> Path:
    p = tmp / name
    p.write_text(text)
    return p


def files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def mtimes(folder: Path) -> dict[str, int]:
    return {str(p.relative_to(folder)): p.stat().st_mtime_ns
            for p in sorted(folder.rglob("*")) if p.is_file()}


def invoke(args: list[str]):
    """The command line; `tltlc sweep` with --allow-outside, as these sweep files, written
    in tmp_path, name the specs of the repository (docs/scale.md)."""
    extra = ["--allow-outside"] if args[:1] == ["sweep"] else []
    return CliRunner().invoke(app, [str(a) for a in [*args, *extra]], prog_name="tltlc")


# ------------------------------------------------------------------- the sweep file


def error_of(tmp: Path, text: str) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        load_sweep(write(tmp, text))
    return info.value


@pytest.mark.parametrize(("edit", "line", "where", "says"), [
    (lambda t: t.replace("format: tltlc.sweep", "format: tltlc.world"), 1, "format",
     "expected 'tltlc.sweep'"),
    (lambda t: t.replace("version: 1", "version: 2"), 2, "version", "not supported"),
    (lambda t: t.replace("episodes: 64", "episode: 64"), 10, "episode", "unknown key"),
    (lambda t: t.replace("gaps-paper: {algo: gaps,", "gaps-paper: {algo: gaps, memroy: 3,"),
     8, "configs.gaps-paper.memroy", "did you mean 'memory'"),
    (lambda t: t.replace("memory: 10", "memory: 0"), 8, "configs.gaps-paper.memory",
     "must be at least 1"),
    (lambda t: t.replace("memory: 10", "memory: true"), 8, "configs.gaps-paper.memory",
     "expected an integer, got the boolean true"),
    (lambda t: t.replace("ppo-default: {}", "ppo-default: {seeds: 3}"), 7,
     "configs.ppo-default.seeds", "given by the sweep"),
    (lambda t: t.replace("memory: 10,", "memory: 10, ppo_lr: 0.5,"), 8,
     "configs.gaps-paper.ppo_lr", "applies to ppo"),
    (lambda t: t.replace("reward: original+rho+J", "reward: original+nope"), 8,
     "configs.gaps-paper.reward", "reward"),
    (lambda t: t.replace("ppo-default: {}", "ppo-default: {ppo_batch: 5}"), 10, "episodes",
     "not a multiple of ppo_batch"),
    (lambda t: t.replace("paper/world.yaml", "paper/nope.yaml"), 5, "tasks[1].world",
     "no such file"),
    (lambda t: t.replace("name: paper,", "name: disjunction,"), 5, "tasks[1].name",
     "given twice"),
    (lambda t: t.replace("name: paper,", "name: ../up,"), 5, "tasks[1].name",
     "cannot name a folder"),
    (lambda t: t.replace("seeds: {count: 4}", "seeds: {count: 0}"), 9, "seeds.count",
     "must be positive"),
])
def test_schema_errors_name_file_line_and_key(tmp_path, edit, line, where, says):
    text = edit(sweep_text())
    err = error_of(tmp_path, text)
    head = err.render().splitlines()[0]
    assert head.startswith(f"{tmp_path / 's.sweep.yaml'}:{line}: error: {where}"), head
    assert says in err.render(), err.render()


def test_empty_and_foreign_files(tmp_path):
    assert "the file is empty" in error_of(tmp_path, "# nothing\n").message
    err = error_of(tmp_path, "tasks: []\n")
    assert "missing key 'format'" in err.message and "tltlc.sweep" in (err.hint or "")
    err = error_of(tmp_path, sweep_text().replace("configs:\n", "configs: {}\nx:\n"))
    assert "unknown key 'x'" in err.message


def test_grid_expands_to_named_configs(tmp_path):
    text = sweep_text(tasks=("paper",), configs={"gaps": "{algo: gaps}", "ppo": "{}"},
                      extra="base: {checkpoint_every: 16}\n"
                            "grid:\n  memory: [2, 3]\n  gamma: [0.9, 0.99]\n")
    sw = load_sweep(write(tmp_path, text))
    names = [c.name for c in sw.configs]
    assert names == [f"{c},memory={m},gamma={g}" for c in ("gaps", "ppo") for m in (2, 3)
                     for g in ("0.9", "0.99")]
    cfg = sw.train_config(sw.tasks[0], sw.configs[1])
    assert (cfg.algo, cfg.graph.memory, cfg.learner.gamma, cfg.run.checkpoint_every) == \
        ("gaps", 2, 0.99, 16)
    assert (cfg.run.seeds, cfg.run.episodes, cfg.run.seed) == (4, 64, 0)
    # a grid alone (configs left out) names its points only
    alone = sweep_text(tasks=("paper",)).split("configs:")[0] + \
        "grid: {memory: [2, 3]}\nseeds: {count: 4, first: 7}\nepisodes: 64\n"
    sw = load_sweep(write(tmp_path, alone))
    assert [c.name for c in sw.configs] == ["memory=2", "memory=3"]
    assert sw.train_config(sw.tasks[0], sw.configs[0]).run.seed == 7
    # a key in both the grid and a configuration, a value twice
    err = error_of(tmp_path, text.replace("gaps: {algo: gaps}", "gaps: {algo: gaps, memory: 4}"))
    assert "memory is also a key of the grid" in err.message
    err = error_of(tmp_path, text.replace("[2, 3]", "[2, 2]"))
    assert err.line is not None and "listed twice" in err.message


# ------------------------------------------------------------------- running sweeps


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """The small sweep with 2 shards, and the same configurations by plain train()."""
    tmp = tmp_path_factory.mktemp("sweep")
    path = write(tmp, sweep_text(shards=2))
    result = sweep(path, tmp / "a", progress=False)
    return tmp, path, result


def test_run_folders_are_train_bytes_and_the_same_for_any_shards(swept, tmp_path):
    tmp, path, result = swept
    out = tmp / "a"
    assert [f"{r.task}/{r.config}" for r in result.runs] == [
        "disjunction/ppo-default", "disjunction/gaps-paper", "paper/ppo-default",
        "paper/gaps-paper"]
    assert result.counts() == {"trained": 4, "resumed": 0, "reused": 0}
    sw = load_sweep(path)
    plain = tmp / "plain"                 # the same depth as OUT: config.json's paths match
    for task, conf in sw.runs():
        train(sw.train_config(task, conf), plain / task.name / conf.name, progress=False)
    for task, conf in sw.runs():
        a = files(out / task.name / conf.name)
        b = files(plain / task.name / conf.name)
        assert sorted(a) == sorted([*b, "report.json"])
        for name, data in b.items():
            assert a[name] == data, (task.name, conf.name, name)
    # one shard: the same bytes, summary.json included
    one = write(tmp, sweep_text(shards=1), "one.sweep.yaml")
    sweep(one, tmp / "b", progress=False)
    a, b = files(out), files(tmp / "b")
    for name in a:
        if name.endswith("report.json"):   # it names its run folder, a/... or b/...
            ra, rb = json.loads(a[name]), json.loads(b[name])
            assert ra.pop("run") != rb.pop("run") and ra == rb
        elif name not in ("summary.md", "summary.json", "timing.json"):
            assert a[name] == b[name], name
    sa, sb = json.loads(a["summary.json"]), json.loads(b["summary.json"])
    assert sa.pop("sweep") == "s.sweep.yaml" and sb.pop("sweep") == "one.sweep.yaml"
    assert sa == sb


def test_rerun_reuses_and_changes_nothing(swept):
    tmp, path, _ = swept
    out = tmp / "a"
    before, stamps = files(out), mtimes(out)
    with pytest.raises(Exception) as info:        # without --resume: refused
        sweep(path, out, progress=False)
    assert "already holds a run" in str(info.value) and "--resume" in str(info.value)
    result = sweep(path, out, resume=True, progress=False)
    assert result.counts() == {"trained": 0, "resumed": 0, "reused": 4}
    assert not any(r.evaluated for r in result.runs)
    assert files(out) == before and mtimes(out) == stamps
    # other settings for a run folder: refused, naming what differs
    changed = write(tmp, sweep_text(shards=2).replace("memory: 10", "memory: 9"), "c.yaml")
    with pytest.raises(Exception) as info:
        sweep(changed, out, resume=True, progress=False)
    assert "other settings" in str(info.value) and "memory" in str(info.value)


def test_summary(swept):
    tmp, _, result = swept
    out = tmp / "a"
    s = json.loads((out / "summary.json").read_text())
    assert s["format"] == "tltlc.sweep.summary" and s["version"] == 1
    assert [t["name"] for t in s["tasks"]] == ["disjunction", "paper"]
    paper = s["tasks"][1]
    assert paper["optimal_makespan"] == 10
    # (togo, togo_dead and ppo_lambda as the PPO run resolved them: exact, start and 0.0;
    # GAPS's own settings of tltlc 0.1.2, which only GAPS runs record)
    assert paper["settings_that_differ"] == ["algo", "reward", "togo", "togo_dead",
                                             "observation", "memory", "ppo_lambda",
                                             "gaps_step_cost", "gaps_lambda", "gaps_baseline"]
    cols = {c["name"]: c for c in paper["configs"]}
    report = json.loads((out / "paper" / "gaps-paper" / "report.json").read_text())
    g = cols["gaps-paper"]
    assert g["run"] == "paper/gaps-paper" and g["settings"]["algo"] == "gaps"
    for key in ("optimal_rate", "greedy_success_rate", "greedy_trap_rate",
                "greedy_mean_steps", "stochastic_success_rate"):
        assert g[key] == report[key]
    assert str(tmp) not in (out / "summary.json").read_text()   # nothing machine-bound
    md = (out / "summary.md").read_text()
    assert "## paper" in md and "| | ppo-default | gaps-paper |" in md
    assert "| optimal |" in md and "| Wilson 95 % |" in md and "| greedy trap share |" in md
    assert "| memory (differs) | 1 | 10 |" in md
    assert ("Settings that differ: `algo`, `reward`, `togo`, `togo_dead`, `observation`, "
            "`memory`, `ppo_lambda`, `gaps_step_cost`, `gaps_lambda`, `gaps_baseline`.") in md
    assert "## Timing" in md and "| paper/gaps-paper |" in md
    timing = json.loads((out / "timing.json").read_text())
    assert timing["runs"]["paper/gaps-paper"]["shards"] == 2


def interrupt_run(monkeypatch: pytest.MonkeyPatch, nth: int) -> list[Path]:
    """Make the sweep driver's ``nth`` call of ``train`` raise KeyboardInterrupt after its
    first chunk, as a Ctrl-C on the driver would; returns the run folders trained so far
    (the list grows as the sweep calls ``train``). ``monkeypatch.undo`` or a new
    ``setattr(driver, "train", ...)`` puts the real one back."""
    real, calls = driver.train, []

    def interrupting(cfg, out, **kw):
        calls.append(Path(out))
        if len(calls) == nth:
            inner = kw["on_episode"]

            def on_episode(e: int) -> None:
                inner(e)
                raise KeyboardInterrupt

            kw["on_episode"] = on_episode
        return real(cfg, out, **kw)

    monkeypatch.setattr(driver, "train", interrupting)
    return calls


def test_interrupt_then_resume_gives_the_same_bytes(swept, tmp_path, monkeypatch):
    tmp, path, _ = swept
    real = driver.train
    interrupt_run(monkeypatch, 3)     # Ctrl-C after the first chunk of the third run
    out = tmp / "c"
    monkeypatch.chdir(tmp)
    done = invoke(["sweep", path, "--out", out, "--quiet"])
    assert done.exit_code == 130, done.output
    assert "interrupted in paper/ppo-default (2 of 4 runs done)" in done.output
    assert "--resume" in done.output
    third = out / "paper" / "ppo-default"
    assert (third / "checkpoint.npz").exists() and not (third / "policy.npz").exists()
    assert not (out / "summary.json").exists()
    monkeypatch.setattr(driver, "train", real)
    done = invoke(["sweep", path, "--out", out, "--quiet", "--resume"])
    assert done.exit_code == 0, done.output
    summary = json.loads(done.stdout)
    assert (summary["reused"], summary["resumed"], summary["trained"]) == (2, 1, 1)
    a, c = files(tmp / "a"), files(out)
    assert sorted(a) == sorted(c)
    for name in a:
        if name.endswith("report.json"):
            ra, rc = json.loads(a[name]), json.loads(c[name])
            ra.pop("run"), rc.pop("run")
            assert ra == rc, name
        elif name not in ("summary.md", "timing.json"):
            assert a[name] == c[name], name
    timing = json.loads((out / "timing.json").read_text())
    assert timing["runs"]["paper/ppo-default"]["calls"] == 2


# --------------------------------------------------------------------- command line


def test_cli_errors_are_one_line(tmp_path, monkeypatch):
    path = write(tmp_path, sweep_text())
    monkeypatch.chdir(tmp_path)

    def refused(args: list, *says: str) -> str:
        done = invoke(["sweep", *args])
        assert done.exit_code == 2, done.output
        lines = done.output.strip().splitlines()
        assert lines[0].startswith("error: ") or ": error: " in lines[0], lines
        assert len(lines) <= 2 and all(not ln.startswith("Traceback") for ln in lines), lines
        for s in says:
            assert s in done.output, done.output
        return done.output

    refused([tmp_path / "missing.yaml"], "cannot read the sweep file (no such file)")
    refused([path, "--executor", "spark"], "--executor: unknown executor 'spark'")
    refused([path, "--address", "auto"], "--address: applies to --executor ray")
    refused([path, "--cpus-per-unit", "2"], "--cpus-per-unit: applies to --executor ray")
    bad = write(tmp_path, sweep_text().replace("memory: 10", "memory: 0"), "bad.yaml")
    refused([bad], f"{bad}:8: error: configs.gaps-paper.memory: must be at least 1")
    assert not (tmp_path / "build").exists()          # nothing written


def test_ray_missing_is_one_line(tmp_path, monkeypatch):
    import importlib

    path = write(tmp_path, sweep_text())
    real = importlib.import_module

    def no_ray(name, *a, **kw):
        if name == "tltlc.learn.ray_executor":
            raise ModuleNotFoundError("No module named 'ray'", name="ray")
        return real(name, *a, **kw)

    monkeypatch.setattr(importlib, "import_module", no_ray)
    done = invoke(["sweep", path, "--executor", "ray", "--out", tmp_path / "o"])
    assert done.exit_code == 2, done.output
    assert "error: --executor ray: Ray is not installed" in done.output
    assert "pip install 'tltlc[ray]'" in done.output
    assert not (tmp_path / "o").exists()


def test_heartbeat_lines_when_stderr_is_not_a_terminal(tmp_path, monkeypatch, capsys):
    path = write(tmp_path, sweep_text(tasks=("paper",), configs={"ppo": "{}"}, shards=1))
    monkeypatch.setenv("TLTLC_HEARTBEAT_SECONDS", "0.001")
    sweep(path, tmp_path / "o")
    err = capsys.readouterr().err.splitlines()
    beats = [ln for ln in err if ln.startswith("sweep ") and " runs, " in ln]
    assert beats and beats[-1].startswith("sweep 1/1 runs, 64/64 episodes (100%)"), err
    assert any("training paper/ppo" in ln for ln in beats), err
    assert any(ln.startswith("sweep: paper/ppo trained in") for ln in err), err
    assert all("\x1b" not in ln for ln in err)
    monkeypatch.setenv("TLTLC_HEARTBEAT_SECONDS", "0")
    with pytest.raises(ConfigError):
        sweep(path, tmp_path / "o2")
    assert not (tmp_path / "o2").exists()


def test_interrupted_sweep_keeps_no_lock(swept):
    tmp, _, _ = swept
    for folder in (tmp / "a", tmp / "c"):
        if folder.exists():
            assert not list(folder.rglob("train.lock"))
    assert os.path.exists(tmp / "a" / "summary.md")


def test_sigint_to_the_driver_exits_130_and_resume_finishes(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    path = write(tmp_path, sweep_text(tasks=("paper",), configs={"ppo": "{}"}, shards=2,
                                      episodes=3200))
    out = tmp_path / "o"
    env = dict(os.environ, TLTLC_HEARTBEAT_SECONDS="0.1")
    cmd = [sys.executable, "-m", "tltlc", "sweep", str(path), "--out", str(out),
           "--allow-outside"]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                            cwd=ROOT, env=env)
    assert proc.stderr is not None
    t0 = time.monotonic()
    for line in proc.stderr:               # the first heartbeat while training: Ctrl-C
        if "training paper/ppo" in line or time.monotonic() - t0 > 60:
            break
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted in paper/ppo" in err and "--resume" in err, err
    run = out / "paper" / "ppo"
    assert (run / "checkpoint.npz").exists() and not (run / "policy.npz").exists()
    assert not (run / "train.lock").exists() and not (out / "train.lock").exists()
    done = subprocess.run([*cmd, "--resume", "--quiet"], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["resumed"] == 1
    assert (run / "policy.npz").exists() and (out / "summary.md").exists()


# ------------------------------------------------------------------- the report section

REPORT = """report:
  title: "A table"
  text: "What it shows."
  reference: {name: "the paper", values: {gaps-paper: 0.25}}
  target: {config: ppo-default, lower_bound: 0.5}
  compare:
    - [ppo-default, gaps-paper]
"""


def test_newcombe_is_the_published_interval():
    from tltlc.learn.reports import newcombe

    # Newcombe (1998), Statistics in Medicine 17, Table II, example (a): 56/70 - 48/80,
    # method 10 (hybrid score): 0.0524 to 0.3339
    lo, hi = newcombe(56, 70, 48, 80)
    assert round(lo, 4) == 0.0524 and round(hi, 4) == 0.3339


def test_training_outcomes_of_hand_made_curves(tmp_path):
    from tltlc.sweep.summary import training_outcomes

    # 20 episodes x 2 seeds: 20 of the 40 succeed, 4 enter the trap; the last tenth (2
    # episodes x 2 seeds) ends in states 3, 3, 3 and 7
    outcome = np.zeros((20, 2), dtype=np.int8)
    outcome[10:] = 1
    outcome[:2] = -1
    last_q = np.zeros((20, 2), dtype=np.int16)
    last_q[18:] = [[3, 3], [3, 7]]
    np.savez(tmp_path / "curves.npz", outcome=outcome, last_q=last_q)
    t = training_outcomes(tmp_path / "curves.npz")
    assert t == {"episodes": 40, "success": 0.5, "trap": 0.1,
                 "last_tenth_ends": [[3, 0.75], [7, 0.25]]}


@pytest.mark.parametrize(("report", "says"), [
    ("report: {compare: [[ppo-default, nope]]}", "no configuration 'nope'"),
    ("report: {compare: [[ppo-default, gaps-paper, ppo-default]]}", "names 2 configurations"),
    ("report: {target: {config: ppo-default}}", "missing key 'lower_bound'"),
    ("report: {reference: {name: x, values: {nope: 0.5}}}", "no configuration 'nope'"),
    ("report: {titel: x}", "did you mean 'title'"),
])
def test_report_errors_name_the_line(tmp_path, report, says):
    err = error_of(tmp_path, sweep_text(extra=report + "\n"))
    head = err.render().splitlines()[0]
    assert head.startswith(f"{tmp_path / 's.sweep.yaml'}:13:"), head
    assert says in err.render()


def test_the_report_section_in_the_summary(swept, tmp_path):
    import shutil

    from tltlc.learn.reports import newcombe, wilson

    tmp, _, _ = swept
    out = tmp_path / "c"
    shutil.copytree(tmp / "a", out)
    path = write(tmp, sweep_text(shards=2, extra=REPORT), "r.sweep.yaml")
    result = sweep(path, out, resume=True, progress=False)
    assert result.counts()["reused"] == 4           # a report changes no run
    s = json.loads((out / "summary.json").read_text())
    assert s["report"] == {"title": "A table", "text": "What it shows.",
                           "reference": "the paper"}
    paper = s["tasks"][1]
    cols = {c["name"]: c for c in paper["configs"]}
    assert cols["gaps-paper"]["reference"] == 0.25 and cols["ppo-default"]["reference"] is None
    a, b = cols["ppo-default"]["optimal_rate"], cols["gaps-paper"]["optimal_rate"]
    (cmp,) = paper["comparisons"]
    assert (cmp["a"], cmp["b"]) == ("ppo-default", "gaps-paper")
    assert cmp["difference"] == pytest.approx((a["count"] - b["count"]) / 4)
    assert cmp["newcombe95"] == list(newcombe(a["count"], 4, b["count"], 4))
    low = wilson(a["count"], 4)[0]
    assert paper["target"] == {"config": "ppo-default", "lower_bound": 0.5,
                               "wilson_low": low, "met": low >= 0.5}
    runs = tmp / "a" / "paper" / "gaps-paper"
    from tltlc.sweep.summary import training_outcomes
    assert cols["gaps-paper"]["training"] == training_outcomes(runs / "curves.npz")
    md = (out / "summary.md").read_text()
    assert md.startswith("# A table\n\nWhat it shows.\n")
    assert "| the paper | – | 25.0 % |" in md
    assert "- optimal rate, `ppo-default` − `gaps-paper`: " in md
    assert "- target: `ppo-default`'s Wilson 95 % lower bound" in md
    assert "| training: success / trap (all episodes) |" in md
