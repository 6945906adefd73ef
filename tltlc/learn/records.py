"""The JSON records of a run folder, typed: ``config.json`` (:class:`RunMeta`) and
``report.json`` (:class:`Report`), as :class:`typing.TypedDict` (they stay plain dicts on
disk and in memory; the type checker checks every key read or written). The key lists that
the readers require (``RUN_KEYS``, ``REPORT_KEYS``, ...) are these declarations' keys, in
the order the files hold them (docs/formats.md, docs/learning.md)."""

from __future__ import annotations

from typing import Any, NotRequired, TypedDict


class _GameShape(TypedDict):
    """``config.json``'s ``game``: what every run has."""

    world: str
    formula: str
    agents: list[str]
    num_actions: list[int]
    observations: int
    horizon: int
    fspa_states: int


class GameShape(_GameShape, total=False):
    """``config.json``'s ``game``: the shape of the game a run was trained on (the keys
    below only where they apply, and in runs written since they exist)."""

    components: list[int]   # a decomposed automaton: its components' sizes


class RunMeta(TypedDict):
    """``config.json`` (``tltlc.run``). A run of format 1 has no ``run_id``."""

    format: str
    version: int
    run_id: NotRequired[str]
    config: dict[str, Any]       # the flat settings (tltlc.learn.config.settings)
    tltlc_version: str
    numpy_version: str
    python_version: str
    sha256: dict[str, str]
    game: GameShape
    seeds: list[int]


class Rate(TypedDict):
    """A share of seeds with its count and Wilson 95 % interval."""

    value: float
    count: int
    wilson95: list[float]


class SeedRow(TypedDict):
    """One row of ``report.json``'s ``per_seed``."""

    seed: int
    greedy_success: bool
    greedy_steps: int
    optimal: bool | None          # None: the optimal makespan is not known (version 3)
    greedy_robustness: float
    stochastic_success: float | None
    greedy_end_state: int
    greedy_best_J: float | None


class Report(TypedDict):
    """``report.json`` (``tltlc.report`` version 3; version 2 lacks ``optimal_reason`` and
    always has an ``optimal_rate``; version 1 also lacks ``run_id``, ``tltlc_version``,
    ``files`` and ``content_sha256``)."""

    format: str
    version: int
    run: str
    run_id: str | None
    tltlc_version: str
    files: dict[str, str | None]
    algo: str
    reward: str
    seeds: int
    episodes_trained: int
    evaluation_episodes: int
    optimal_makespan: int | None
    optimal_reason: str | None    # why optimal_makespan is None (version 3)
    makespan_lower_bound: int | None   # the optimum, else the time-to-go bound (version 3)
    time_to_go: str | None        # the togo reward's time-to-go: exact or bound (version 3)
    horizon: int
    optimal_rate: Rate | None     # None: the optimal makespan is not known (version 3)
    greedy_success_rate: Rate
    greedy_trap_rate: float
    greedy_mean_steps: float
    greedy_mean_steps_success: float | None
    stochastic_success_rate: float | None
    robustness: dict[str, float]
    end_states: list[dict[str, Any]]
    best_J: dict[str, Any]
    best_Jw: dict[str, Any] | None
    trap_share: dict[str, float | None]
    training_end_states: dict[str, Any] | None
    per_seed: list[SeedRow]
    content_sha256: str
    # a stochastic world only (docs/learning.md, "Evaluation in a stochastic world")
    stochastic_world: NotRequired[dict[str, Any]]


def keys(record: type) -> tuple[str, ...]:
    """The keys a record must have, in declaration order (``NotRequired`` ones left out:
    files written before such a key existed lack it)."""
    required = getattr(record, "__required_keys__", frozenset(record.__annotations__))
    return tuple(k for k in record.__annotations__ if k in required)


RUN_KEYS = keys(RunMeta)
GAME_KEYS = keys(GameShape)
# (the postponed annotations hide NotRequired from TypedDict: a report's optional keys)
REPORT_OPTIONAL = ("stochastic_world",)
REPORT_KEYS = tuple(k for k in keys(Report) if k not in REPORT_OPTIONAL)
PER_SEED_KEYS = keys(SeedRow)
