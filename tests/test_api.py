"""The public library API (``tltlc.__all__``), its generated reference (docs/api.md) and the
PettingZoo adapter's documented behaviour (docs/pettingzoo.md)."""

from __future__ import annotations

import contextlib
import importlib
import io
import re
import subprocess
import sys
from pathlib import Path

import pytest

import tltlc

ROOT = Path(__file__).resolve().parents[1]

# where each public name is defined, written out here (not read from tltlc/__init__.py)
WHERE = {
    "parse_spec": "tltlc.logic.parse", "parse_formula": "tltlc.logic.parse",
    "to_text": "tltlc.logic.printer", "robustness": "tltlc.logic.robustness",
    "robustness_batch": "tltlc.logic.robustness", "compile_formula": "tltlc.automata.fspa",
    "Fspa": "tltlc.automata.fspa", "load_world": "tltlc.world.load",
    "World": "tltlc.world.model", "load_task": "tltlc.task", "Task": "tltlc.task",
    "compile_text": "tltlc.compile", "CompileResult": "tltlc.compile",
    "plan": "tltlc.product.plan", "Plan": "tltlc.product.plan",
    "VecEnv": "tltlc.game.env", "Rewards": "tltlc.game.rewards",
    "Observation": "tltlc.game.rewards", "Episode": "tltlc.game.env", "make_env": "tltlc.game.env",
    "parallel_env": "tltlc.game.pettingzoo",
    "parallel_env_from_files": "tltlc.game.pettingzoo",
    "FspaParallelEnv": "tltlc.game.pettingzoo",
    "TrainConfig": "tltlc.learn.config", "train": "tltlc.learn.train",
    "RunResult": "tltlc.learn.train", "evaluate": "tltlc.learn.evaluate",
    "TltlcError": "tltlc.errors", "SpecError": "tltlc.errors", "WorldError": "tltlc.errors",
    "TaskError": "tltlc.errors", "ArtifactError": "tltlc.errors",
    "CompileLimitError": "tltlc.errors", "TraceError": "tltlc.errors",
    "PlanError": "tltlc.errors", "GameError": "tltlc.product.dynamics",
}


def test_all_is_the_public_api() -> None:
    assert set(tltlc.__all__) == {"__version__", *WHERE}
    assert len(tltlc.__all__) == len(set(tltlc.__all__))
    # the brief's minimum: the task loader, the planner, training, evaluation and the envs
    assert {"load_task", "plan", "train", "TrainConfig", "evaluate", "VecEnv",
            "parallel_env"} <= set(tltlc.__all__)


@pytest.mark.parametrize("name", sorted(WHERE))
def test_each_name_is_the_real_object(name: str) -> None:
    assert getattr(tltlc, name) is getattr(importlib.import_module(WHERE[name]), name)
    errors = [n for n, m in WHERE.items() if n.endswith("Error")]
    if name in errors:
        assert issubclass(getattr(tltlc, name), tltlc.TltlcError)


def test_dir_lists_the_lazy_names() -> None:
    assert set(tltlc.__all__) <= set(dir(tltlc))
    assert "__version__" in dir(tltlc) and "__name__" in dir(tltlc)
    with pytest.raises(AttributeError, match="no_such_name"):
        tltlc.no_such_name  # noqa: B018


def test_import_tltlc_stays_light() -> None:
    """``import tltlc`` (and ``dir``) loads no numpy; the names load on first use."""
    code = ("import sys, tltlc; dir(tltlc); print('numpy' in sys.modules); "
            "tltlc.load_task; print('numpy' in sys.modules); "
            "tltlc.VecEnv; print('numpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True, timeout=60).stdout.split()
    assert out == ["False", "False", "True"]


def test_api_reference_is_current() -> None:
    from tltlc.docs_api import api_reference

    assert (ROOT / "docs" / "api.md").read_text() == api_reference(), (
        "docs/api.md is stale: run `python -m tltlc.docs_api > docs/api.md` (make docs-api)")


def test_api_reference_documents_every_name() -> None:
    text = (ROOT / "docs" / "api.md").read_text()
    headings = re.findall(r"^### `tltlc\.(\w+)`$", text, re.M)
    assert sorted(headings) == sorted(WHERE)
    # a signature and a docstring, from the objects themselves
    assert "load_task(spec: str | Path, world: str | Path | None = None" in text
    assert "The task of the spec file ``spec``" in text
    assert "| `observation` | `ObservationSettings` | (built) | What each agent observes" in text
    assert "```python" not in text  # tests/test_docs.py would run such blocks


# ------------------------------------------------------------------ the PettingZoo adapter

def _pettingzoo_example() -> str:
    text = (ROOT / "docs" / "pettingzoo.md").read_text()
    found = re.findall(r"^## Example\n.*?```python\n(.*?)```", text, re.M | re.S)
    assert len(found) == 1
    return found[0]


def test_the_documented_example_runs_to_the_end() -> None:
    pytest.importorskip("pettingzoo", reason="the optional pettingzoo extra is missing")
    scope: dict = {}
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(_pettingzoo_example(), "docs/pettingzoo.md#example", "exec"), scope)
    lines = out.getvalue().splitlines()
    assert len(lines) == 2
    env = scope["env"]
    assert isinstance(env, tltlc.FspaParallelEnv) and env.agents == []
    # the paper world's horizon is 50 steps: an episode ends by then, truncated only there
    assert 1 <= scope["steps"] <= 50
    if scope["outcome"] == "truncated":
        assert scope["steps"] == 50 and not any(scope["terms"].values())
    else:
        assert all(scope["terms"].values())
    assert lines[0].startswith(f"t={scope['steps']} q=")
    assert set(scope["returns"]) == {"r1", "r2"}
    assert lines[1].startswith(f"{scope['outcome']} after {scope['steps']} steps")


def _paper_env(**kwargs):
    pytest.importorskip("pettingzoo", reason="the optional pettingzoo extra is missing")
    paper = ROOT / "specs" / "paper"
    return tltlc.parallel_env_from_files(str(paper / "spec.tltl"), str(paper / "world.yaml"),
                                         **kwargs)


def test_the_adapter_observes_what_train_observes() -> None:
    from tltlc.learn.groups import resolve_observation
    from tltlc.world.load import load_world

    env = _paper_env()
    cfg = tltlc.TrainConfig.of(spec="s", world="w")
    assert cfg.observation.terms == "auto"   # resolved per world: the paper's keeps the clock
    resolved = resolve_observation(cfg, load_world(ROOT / "specs/paper/world.yaml"))
    assert env.vec.observation == resolved.observation.terms == "vertex+services+clock"
    assert _paper_env(observation="vertex").vec.observation == "vertex"


@pytest.mark.parametrize("mode", ["human", "rgb_array", "ANSI", ""])
def test_unknown_render_modes_are_refused(mode: str) -> None:
    with pytest.raises(tltlc.GameError, match="render_mode") as err:
        _paper_env(render_mode=mode)
    assert "ansi" in (err.value.hint or "")


def test_ansi_and_no_render_mode() -> None:
    env = _paper_env(render_mode="ansi")
    env.reset(seed=0)
    # the paper world's starts: r1 at vertex 4, r2 at vertex 18 (tests/test_pettingzoo.py)
    labels = env.world.graph.labels
    assert env.render() == f"t=0 q={env.state()[-1]} at={[labels[4], labels[18]]}"
    plain = _paper_env()
    plain.reset(seed=0)
    assert plain.render() is None


def test_the_class_is_importable_at_module_level() -> None:
    pettingzoo = pytest.importorskip("pettingzoo")
    from tltlc.game.pettingzoo import FspaParallelEnv

    assert issubclass(FspaParallelEnv, pettingzoo.ParallelEnv)
    assert FspaParallelEnv.__qualname__ == "FspaParallelEnv"
    assert isinstance(_paper_env(), FspaParallelEnv)
