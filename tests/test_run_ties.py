"""Run files that lie are not believed (issue 27, item 4): each test is an attack on a run
folder, and each would pass unnoticed on a tree without the run's tie.

A run's files are tied together (docs/learning.md, "Run folder"): ``config.json`` records
the run's id, every npz records that id, the tltlc version that wrote it and its list of
members, and ``report.json`` records the run's id, the fingerprints of the files it was
computed from and its own digest. The attacks: a field removed from each artifact (every
member of every file, one at a time), a config.json edited or without the hash of an input,
a policy.npz without ``tau``, a checkpoint without ``param_updates_done``, a policy or
curves of another configuration of the same task, a run of another build of the same
version, a file of a newer run format, a hand-edited report.json or another run's in a
resumed sweep, and runs of the old format (read, with one warning per file).
"""

from __future__ import annotations

import io
import json
import os
import shutil
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from tltlc.cli import app
from tltlc.errors import TltlcError
from tltlc.learn import TrainConfig
from tltlc.learn.runs import load_npz, read_checkpoint, read_run
from tltlc.learn.train import TrainingInterrupted, train
from tltlc.render.curves import run_curve
from tltlc.sweep.driver import sweep

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "specs" / "paper"
SPEC, WORLD = str(PAPER / "spec.tltl"), str(PAPER / "world.yaml")
TIE = ("run_id", "tltlc_version", "members")   # what an npz of run format 2 carries
NEW_REPORT_KEYS = ("run_id", "tltlc_version", "files", "content_sha256")


def invoke(args: list) -> object:
    return CliRunner().invoke(app, [str(a) for a in args], prog_name="tltlc")


def small(algo: str = "ppo", **kw) -> TrainConfig:
    extra = {"ppo_batch": 4} if algo == "ppo" else {}
    return TrainConfig.of(spec=SPEC, world=WORLD, seeds=2, episodes=16, algo=algo,
                       checkpoint_every=0, **{**extra, **kw})


def npz_arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    buf = io.BytesIO()
    np.savez(buf, **arrays)   # type: ignore[arg-type]
    path.write_bytes(buf.getvalue())


def rewrite_npz(path: Path, **changes) -> None:
    """``path`` with the members of ``changes`` replaced (None: removed), nothing else."""
    arrays = npz_arrays(path)
    for k, v in changes.items():
        if v is None:
            arrays.pop(k)
        else:
            arrays[k] = v
    write_npz(path, arrays)


def edit_json(path: Path, edit) -> None:
    obj = json.loads(path.read_text())
    edit(obj)
    path.write_text(json.dumps(obj, indent=2))


def as_old_run(run: Path) -> None:
    """Rewrite the run folder ``run`` as a run of run format 1 (before the tie) wrote it:
    no run id in config.json, no tie in the npz files, a report of version 1."""
    edit_json(run / "config.json", lambda m: (m.pop("run_id", None), m.update(version=1)))
    for name in ("policy.npz", "curves.npz", "checkpoint.npz"):
        if (run / name).exists():
            arrays = {k: v for k, v in npz_arrays(run / name).items() if k not in TIE}
            write_npz(run / name, {**arrays, "version": np.array(1)})
    if (run / "report.json").exists():
        edit_json(run / "report.json",
                  lambda r: ([r.pop(k, None) for k in NEW_REPORT_KEYS], r.update(version=1)))


def refused(result, *names: str) -> str:
    """An exit code 2 whose one message names every one of ``names``; no traceback."""
    out = result.stdout + result.stderr
    assert result.exit_code == 2, out
    assert "Traceback" not in out and "internal error" not in out, out
    for name in names:
        assert name in result.stderr, (name, result.stderr)
    return result.stderr


@pytest.fixture(autouse=True)
def _crash_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))   # crash reports here


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """Tiny trained runs of the paper task (about a second each): PPO (evaluated, so with a
    report.json), PPO with another learning rate (another configuration of the same task:
    the same shapes), Q-learning, and PPO stopped by Ctrl-C at episode 8 of 16."""
    from tltlc.learn.evaluate import evaluate

    base = tmp_path_factory.mktemp("ties")
    out = {"ppo": base / "ppo", "other": base / "other", "qlearning": base / "qlearning",
           "cut": base / "cut"}
    train(small(), out["ppo"], progress=False)
    evaluate(out["ppo"], episodes=1)
    train(small(ppo_lr=0.05), out["other"], progress=False)
    evaluate(out["other"], episodes=1)
    train(small("qlearning"), out["qlearning"], progress=False)

    def stop(e: int) -> None:
        if e >= 8:
            raise KeyboardInterrupt

    with pytest.raises(TrainingInterrupted):
        train(small(), out["cut"], progress=False, on_episode=stop)
    return out


@pytest.fixture
def copy(runs, tmp_path: Path):
    """A fresh copy of one of the runs, for one test to attack."""
    def make(name: str = "ppo") -> Path:
        dst = tmp_path / name
        shutil.copytree(runs[name], dst)
        return dst
    return make


# ------------------------------------------------------------------------ the findings


@pytest.mark.parametrize("what", ["spec", "world", "fspa"])
def test_config_without_an_input_hash_is_refused(copy, what):
    """A config.json without the hash of an input no longer skips that input's check."""
    run = copy()
    edit_json(run / "config.json", lambda m: m["sha256"].pop(what))
    refused(invoke(["evaluate", run, "--episodes", "1"]), "config.json", f"sha256.{what}")


def test_a_q_learning_run_without_its_reward_is_not_reported_with_the_default(copy):
    """A config.json without ``reward``: not the default reward (original+togo) in the
    report, but an error that names the key."""
    run = copy("qlearning")
    edit_json(run / "config.json", lambda m: m["config"].pop("reward"))
    result = invoke(["evaluate", run, "--episodes", "1"])
    assert "original+togo" not in result.stdout
    refused(result, "config.json", "config.reward")


def test_an_edited_config_json_is_refused(copy):
    """A config.json whose settings were changed after training (a valid reward, another
    than the run's) no longer gives its run id: refused, not reported as the run's."""
    run = copy("qlearning")
    edit_json(run / "config.json", lambda m: m["config"].update(reward="original+rho"))
    result = invoke(["evaluate", run, "--episodes", "1"])
    assert "original+rho" not in result.stdout
    refused(result, "config.json", "edited")


def test_a_checkpoint_without_param_updates_done_does_not_resume(copy):
    """A checkpoint without PPO's update counter would resume with other schedules (other
    curves than the intact checkpoint's): an error naming the member instead."""
    run = copy("cut")
    assert read_checkpoint(run / "checkpoint.npz").episode == 8
    rewrite_npz(run / "checkpoint.npz", param_updates_done=None)
    with pytest.raises(TltlcError) as err:
        train(small(), run, resume=True, progress=False)
    assert "checkpoint.npz" in err.value.message and "param_updates_done" in err.value.message
    assert err.value.exit_code == 2


def test_a_policy_without_tau_is_an_error_not_a_crash(copy):
    run = copy()
    rewrite_npz(run / "policy.npz", tau=None)
    refused(invoke(["evaluate", run, "--episodes", "1"]), "policy.npz", "tau")


def test_a_run_of_another_build_says_so(copy, tmp_path, monkeypatch):
    """A run trained by a build whose compiler gives another automaton for the same spec
    (the same version number): not "the fspa file changed" (there is no such file), but
    what happened, and which tltlc wrote the run."""
    import tltlc.task

    real = tltlc.task.fspa_sha256
    with monkeypatch.context() as m:   # the other build: another automaton, same version
        m.setattr(tltlc.task, "fspa_sha256", lambda fspa: "0" * 64)
        train(small("qlearning"), tmp_path / "older", progress=False)
    assert tltlc.task.fspa_sha256 is real
    err = refused(invoke(["evaluate", tmp_path / "older", "--episodes", "1"]),
                  "tltlc", "automaton")
    assert "fspa file changed" not in err


@pytest.mark.parametrize("name", ["config.json", "policy.npz", "curves.npz"])
def test_a_newer_run_format_names_the_tltlc_that_wrote_it(copy, name):
    run = copy()
    if name == "config.json":
        edit_json(run / name, lambda m: m.update(version=3, tltlc_version="9.1.0"))
    else:
        rewrite_npz(run / name, version=np.array(3), tltlc_version=np.array("9.1.0"))
    args = ["evaluate", run, "--episodes", "1"] if name != "curves.npz" else \
        ["render", "curves", run, "-o", run / "c.png"]
    refused(invoke(args), name, "version 3", "written by tltlc 9.1.0", "versions 1-2")


@pytest.mark.parametrize(("name", "command"), [("policy.npz", "evaluate"),
                                               ("curves.npz", "evaluate"),
                                               ("curves.npz", "render")])
def test_a_file_of_another_configuration_is_refused(runs, copy, name, command):
    """policy.npz or curves.npz of another configuration of the same task (same seeds and
    shapes, another learning rate) copied into a run folder: not evaluated or drawn as
    this run's."""
    run = copy()
    shutil.copyfile(runs["other"] / name, run / name)
    args = ["evaluate", run, "--episodes", "1"] if command == "evaluate" else \
        ["render", "curves", run, "--all-seeds", "-o", run / "c.png"]
    refused(invoke(args), name, "another run")


@pytest.mark.parametrize("name", ["policy.npz", "curves.npz", "checkpoint.npz"])
def test_an_old_format_file_in_a_new_run_is_refused(copy, name):
    """A file written without the tie (run format 1) in a run of format 2: it cannot be
    this run's (the run wrote files of its format), so it is refused, not read as old."""
    run = copy()
    arrays = {k: v for k, v in npz_arrays(run / name).items() if k not in TIE}
    write_npz(run / name, {**arrays, "version": np.array(1)})
    reader = {"policy.npz": lambda: load_npz(run / name, "tltlc.policy"),
              "curves.npz": lambda: load_npz(run / name, "tltlc.curves"),
              "checkpoint.npz": lambda: read_checkpoint(run / name)}[name]
    with pytest.raises(TltlcError) as err:
        reader()
    assert name in err.value.message and "run format 1" in err.value.message


# ------------------------------------------------------- every field of every artifact


def _config_fields(meta: dict) -> Iterator[str]:
    for key, value in meta.items():
        yield key
        if isinstance(value, dict):
            yield from (f"{key}.{k}" for k in value)


def _report_fields(report: dict) -> Iterator[str]:
    yield from report
    yield from (f"per_seed[0].{k}" for k in report["per_seed"][0])


def _without(obj: dict, field: str) -> dict:
    out = json.loads(json.dumps(obj))
    if field.startswith("per_seed[0]."):
        out["per_seed"][0].pop(field.split(".", 1)[1])
    elif "." in field:
        head, tail = field.split(".", 1)
        out[head].pop(tail)
    else:
        out.pop(field)
    return out


def _refusal(read, name: str, field: str) -> str | None:
    """None where ``read()`` raises an error (exit code 2) naming the file ``name`` and
    the field, else what it did."""
    try:
        read()
    except TltlcError as err:
        text = err.render()
        if err.exit_code == 2 and name in text and field.split(".")[-1] in text:
            return None
        return f"{field}: {text.splitlines()[0]}"
    except Exception as exc:   # noqa: BLE001 - a crash is one of the findings
        return f"{field}: crashed ({type(exc).__name__}: {exc})"
    return f"{field}: accepted"


@pytest.mark.parametrize("name", ["config.json", "policy.npz", "curves.npz", "checkpoint.npz",
                                  "report.json"])
def test_every_field_removed_is_an_error_naming_it(copy, name):
    """For each member of the artifact (each key and each setting of config.json, each
    key of report.json and of its rows), the run folder without that one field is refused
    by its reader with an error naming the file and the field: never a default, a crash,
    or a silent acceptance."""
    run = copy("cut" if name == "checkpoint.npz" else "ppo")
    path = run / name
    original = path.read_bytes()
    bad: list[str] = []
    if name.endswith(".json"):
        obj = json.loads(original)
        fields = list(_config_fields(obj) if name == "config.json" else _report_fields(obj))
        read = (lambda: read_run(run)) if name == "config.json" else \
            (lambda: run_curve(run))   # render curves reads the report's seeds
        for field in fields:
            path.write_text(json.dumps(_without(obj, field), indent=2))
            bad.append(_refusal(read, name, field) or "")
    else:
        arrays = npz_arrays(path)
        fields = list(arrays)
        read = {"policy.npz": lambda: load_npz(path, "tltlc.policy"),
                "curves.npz": lambda: load_npz(path, "tltlc.curves"),
                "checkpoint.npz": lambda: read_checkpoint(path)}[name]
        for field in fields:
            write_npz(path, {k: v for k, v in arrays.items() if k != field})
            bad.append(_refusal(read, name, field) or "")
    path.write_bytes(original)
    assert len(fields) > 8, fields
    assert [b for b in bad if b] == [], f"{name}: fields whose removal is not refused"


# --------------------------------------------------------------------- reports in a sweep


SWEEP = """format: tltlc.sweep
version: 1
tasks:
  - {name: paper, spec: paper/spec.tltl, world: paper/world.yaml}
configs:
  ppo: {ppo_batch: 4}
  gaps: {algo: gaps, memory: 2, reward: original+rho+J, observation: vertex}
seeds: {count: 2}
episodes: 16
evaluate: {episodes: 2}
shards: 1
"""


@pytest.fixture(scope="module")
def swept(tmp_path_factory) -> Path:
    """A finished sweep of two configurations, with relative paths (so that a copy of the
    folder elsewhere is the same sweep: its reports name their run folders relatively)."""
    base = tmp_path_factory.mktemp("sweep")
    (base / "paper").mkdir()
    for f in ("spec.tltl", "world.yaml"):
        shutil.copyfile(PAPER / f, base / "paper" / f)
    (base / "s.sweep.yaml").write_text(SWEEP)
    here = os.getcwd()
    os.chdir(base)
    try:
        sweep("s.sweep.yaml", "out", progress=False, warn=lambda m: None)
    finally:
        os.chdir(here)
    return base


def _summary_rows(out: Path) -> dict[str, dict]:
    s = json.loads((out / "summary.json").read_text())
    return {c["name"]: c for t in s["tasks"] for c in t["configs"]}


@pytest.mark.parametrize("attack", ["edited", "another-run"])
def test_a_resumed_sweep_does_not_take_a_lying_report(swept, tmp_path, monkeypatch, attack):
    """A finished run's report.json hand-edited (its optimal count and flags), or replaced
    by another configuration's (naming this run's folder): the resumed sweep's summary has
    the run's true figures, not the report's."""
    work = tmp_path / "work"
    shutil.copytree(swept, work)
    monkeypatch.chdir(work)
    truth = _summary_rows(Path("out"))
    report = Path("out/paper/ppo/report.json")
    if attack == "edited":
        def lie(r: dict) -> None:
            r["optimal_rate"].update(count=2, value=1.0)
            r["greedy_success_rate"].update(count=2, value=1.0)
            for row in r["per_seed"]:
                row.update(optimal=True, greedy_success=True)
        edit_json(report, lie)
    else:
        other = json.loads(Path("out/paper/gaps/report.json").read_text())
        other["run"] = json.loads(report.read_text())["run"]
        report.write_text(json.dumps(other, indent=2))
    notes: list[str] = []
    sweep("s.sweep.yaml", "out", resume=True, progress=False, warn=notes.append)
    rows = _summary_rows(Path("out"))
    assert rows["ppo"] == truth["ppo"], (rows["ppo"], truth["ppo"])
    assert rows["gaps"] == truth["gaps"]
    assert json.loads(report.read_text())["algo"] == "ppo"   # evaluated again
    assert any("report.json" in n for n in notes), notes


# ---------------------------------------------------------------------------- old runs


def test_an_old_run_is_read_with_one_warning_per_file(copy, tmp_path):
    """A run folder of run format 1 (before the tie) still evaluates and renders, and says
    once per file that it cannot be checked against its config."""
    run = copy()
    as_old_run(run)
    result = invoke(["evaluate", run, "--episodes", "1"])
    assert result.exit_code == 0, result.output
    lines = [x for x in result.stderr.splitlines() if "run format 1" in x]
    assert sorted(Path(x.split(":")[0]).name for x in lines) == \
        ["config.json", "curves.npz", "policy.npz"], result.stderr
    assert result.stderr.count("\n") == len(lines), result.stderr   # nothing else
    res = invoke(["render", "curves", run, "--all-seeds", "-o", tmp_path / "c.png"])
    assert res.exit_code == 0 and res.stderr.count("run format 1") == 2, res.output


def test_an_old_run_resumes_in_its_own_format(runs, copy):
    """A run of run format 1 stopped by Ctrl-C resumes (with a warning per file it reads)
    and goes on writing files of its format: the same arrays as the run resumed in the new
    format, without the tie."""
    run = copy("cut")
    as_old_run(run)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        train(small(), run, resume=True, progress=False)
    said = {Path(str(w.message).split(":")[0]).name for w in caught
            if "run format 1" in str(w.message)}
    assert said >= {"config.json", "checkpoint.npz"}, [str(w.message) for w in caught]
    assert "run_id" not in json.loads((run / "config.json").read_text())
    for name in ("policy.npz", "curves.npz", "checkpoint.npz"):
        old, new = npz_arrays(run / name), npz_arrays(runs["ppo"] / name)
        assert int(old["version"]) == 1 and not set(TIE) & set(old), name
        assert sorted(old) == sorted(k for k in new if k not in TIE), name
        for k in old:
            if k != "version":
                assert old[k].tobytes() == new[k].tobytes(), (name, k)
