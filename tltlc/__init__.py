"""tltlc: a TLTL specification compiler and trainer for teams of robots.

The public library API is the names of ``__all__`` (docs/api.md lists them with their
signatures and docstrings). They are imported lazily, on first use, so that ``import tltlc``
(and ``tltlc compile``) never pays for numpy; ``dir(tltlc)`` lists them all the same.
"""

from __future__ import annotations

__version__ = "0.1.2"

from typing import TYPE_CHECKING, Any

# name -> the module that defines it, in the order of docs/api.md
_EXPORTS = {
    # the TLTL language and the automaton
    "parse_spec": "tltlc.logic.parse",
    "parse_formula": "tltlc.logic.parse",
    "to_text": "tltlc.logic.printer",
    "robustness": "tltlc.logic.robustness",
    "robustness_batch": "tltlc.logic.robustness",
    "compile_formula": "tltlc.automata.fspa",
    "Fspa": "tltlc.automata.fspa",
    # worlds, tasks, the compile stage and the planner
    "load_world": "tltlc.world.load",
    "World": "tltlc.world.model",
    "load_task": "tltlc.task",
    "Task": "tltlc.task",
    "compile_text": "tltlc.compile",
    "CompileResult": "tltlc.compile",
    "plan": "tltlc.product.plan",
    "Plan": "tltlc.product.plan",
    # the game
    "VecEnv": "tltlc.game.env",
    "Rewards": "tltlc.game.rewards",
    "Observation": "tltlc.game.rewards",
    "Episode": "tltlc.game.env",
    "make_env": "tltlc.game.env",
    "parallel_env": "tltlc.game.pettingzoo",
    "parallel_env_from_files": "tltlc.game.pettingzoo",
    "FspaParallelEnv": "tltlc.game.pettingzoo",
    # training and evaluation
    "TrainConfig": "tltlc.learn.config",
    "train": "tltlc.learn.train",
    "RunResult": "tltlc.learn.train",
    "evaluate": "tltlc.learn.evaluate",
    # the errors a user can get
    "TltlcError": "tltlc.errors",
    "SpecError": "tltlc.errors",
    "WorldError": "tltlc.errors",
    "TaskError": "tltlc.errors",
    "ArtifactError": "tltlc.errors",
    "CompileLimitError": "tltlc.errors",
    "TraceError": "tltlc.errors",
    "PlanError": "tltlc.errors",
    "GameError": "tltlc.product.dynamics",
}

if TYPE_CHECKING:
    from .automata.fspa import Fspa, compile_formula
    from .compile import CompileResult, compile_text
    from .errors import (
        ArtifactError,
        CompileLimitError,
        PlanError,
        SpecError,
        TaskError,
        TltlcError,
        TraceError,
        WorldError,
    )
    from .game.env import Episode, VecEnv, make_env
    from .game.pettingzoo import FspaParallelEnv, parallel_env, parallel_env_from_files
    from .game.rewards import Observation, Rewards
    from .learn.config import TrainConfig
    from .learn.evaluate import evaluate
    from .learn.train import RunResult, train
    from .logic.parse import parse_formula, parse_spec
    from .logic.printer import to_text
    from .logic.robustness import robustness, robustness_batch
    from .product.dynamics import GameError
    from .product.plan import Plan, plan
    from .task import Task, load_task
    from .world.load import load_world
    from .world.model import World

# the same names as _EXPORTS (tests/test_api.py checks), spelled out for linters
__all__ = [
    "__version__",
    "parse_spec",
    "parse_formula",
    "to_text",
    "robustness",
    "robustness_batch",
    "compile_formula",
    "Fspa",
    "load_world",
    "World",
    "load_task",
    "Task",
    "compile_text",
    "CompileResult",
    "plan",
    "Plan",
    "VecEnv",
    "Rewards",
    "Observation",
    "Episode",
    "make_env",
    "parallel_env",
    "parallel_env_from_files",
    "FspaParallelEnv",
    "TrainConfig",
    "train",
    "RunResult",
    "evaluate",
    "TltlcError",
    "SpecError",
    "WorldError",
    "TaskError",
    "ArtifactError",
    "CompileLimitError",
    "TraceError",
    "PlanError",
    "GameError",
]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'tltlc' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # imported once; later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
