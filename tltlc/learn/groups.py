"""The setting groups that every learner shares: the inputs, the run, the reward, the
observation and the policy graphs (:class:`~tltlc.learn.config.TrainConfig` holds one of
each and the learner's own ``Config``). Each field is declared once, with its bound and
flat name (:func:`~tltlc.knobs.knob`) and its documentation (the string under it).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar

from ..game.rewards import (
    DEFAULT_OBSERVATION,
    DEFAULT_REWARD,
    RewardParams,
    parse_observation,
    parse_reward,
)
from ..knobs import knob, like

MAX_SEED = 2**63 - 1  # seeds are int64 in policy.npz and curves.npz


@dataclass(frozen=True)
class Inputs:
    """The files a run is trained on (paths; absolute once resolved)."""

    spec: str
    """Path of the TLTL specification (``.tltl``)."""
    world: str
    """Path of the world file (YAML, docs/world.md)."""
    weights: str | None = None
    """Optional YAML file of FSPA edge weights for the energy J (docs/formats.md)."""

    PATHS: ClassVar[tuple[str, ...]] = ("spec", "world", "weights")


@dataclass(frozen=True)
class RunSettings:
    """How long, how many seeds, and how often to checkpoint."""

    episodes: int = knob(10_000, ge=1, flag="--episodes", help="Training episodes per seed")
    """Training episodes per seed (the paper: 10 000)."""
    seeds: int = knob(1, ge=1, flag="--seeds", help="How many seeds")
    """Number of independent training runs S (the paper: 500); they advance together as one
    vectorized batch."""
    seed: int = knob(0, ge=0, flag="--seed", help="The first seed")
    """First seed: the runs use the seeds ``seed, seed + 1, ..., seed + seeds - 1``. Seed s
    gives the same result alone or in any batch."""
    checkpoint_every: int = knob(1000, ge=0)
    """Write ``checkpoint.npz`` every this many episodes (0: only at the end and on Ctrl-C)."""

    def problems(self) -> list[tuple[str, str, str | None]]:
        last = self.seed + self.seeds - 1
        if self.seed >= 0 and self.seeds >= 1 and last > MAX_SEED:
            return [("seed", f"the last seed, seed + seeds - 1 = {last}, is beyond {MAX_SEED} "
                     "(2^63 - 1: run files store seeds as int64)",
                     f"choose a first seed of at most {MAX_SEED - self.seeds + 1} for "
                     f"{self.seeds} seeds")]
        return []

    @property
    def seed_list(self) -> list[int]:
        return list(range(self.seed, self.seed + self.seeds))


@dataclass(frozen=True)
class RewardSettings:
    """The reward terms and their constants (docs/rewards.md)."""

    terms: str = knob(DEFAULT_REWARD, flat="reward", parse=parse_reward, flag="--reward",
                      help="A sum of terms, e.g. original+rho+J", complete="reward")
    """Reward terms summed per agent and step (docs/rewards.md), e.g. ``original``,
    ``original+rho``, ``original+rho+J`` (the paper's), ``original+phi`` (the former
    default), ``original+togo`` (the default)."""
    C: float = like(RewardParams, "C")
    """The constant C of the original reward, Eq. 1 (the paper: 1)."""
    kappa: float = like(RewardParams, "kappa")
    """Weight of the progress term g in the potential of the ``phi`` reward term,
    ``Phi = -Jw(q) + kappa * g(x, q)`` (docs/rewards.md)."""
    phi_g: str = like(RewardParams, "phi_g")
    """The progress term g of the ``phi`` potential: ``go`` (the go(s) atoms of the next
    downhill edges), ``go-mean`` (the same, a shared request counting its owners' mean
    distance instead of the largest) or ``rho`` (the robustness of the exit guard)."""
    phi_end: str = like(RewardParams, "phi_end")
    """The potential of the ``phi`` reward term once an episode ends: ``zero`` (Ng et al.
    1999; the shaped return then differs from the unshaped one by the constant -Phi(s_0))
    or ``hold`` (the potential of the state the episode ends in, so that the progress
    made by the end is paid for; docs/rewards.md)."""
    togo: str = like(RewardParams, "togo", flag="--togo",
                     help="The time-to-go of the togo reward: auto (exact where its table "
                     "fits, else the bound), exact or bound")
    """The time-to-go of the ``togo`` reward term: ``exact`` (the planner's table over
    every position tuple), ``bound`` (a lower bound from each agent's own distances and the
    automaton, no joint search: docs/rewards.md, "The time-to-go bound") or ``auto`` (exact
    where its table certainly fits, else the bound; the run's config.json records which)."""
    togo_share: str = like(RewardParams, "togo_share", flag="--togo-share",
                           help="With the bound: agent (each agent's own bound as its "
                           "potential) or team (one potential)")
    """With the time-to-go bound: ``agent`` (agent ``i``'s potential is its own bound
    ``-H_i``: shaping per agent; the default) or ``team`` (every agent's potential is
    ``-LB``). Without the bound it does not apply."""
    togo_dead: str = like(RewardParams, "togo_dead", flag="--togo-dead",
                          help="The potential where success is out of reach: auto (local "
                          "with the bound or with gaps, else start), start or local")
    """The ``togo`` potential of a state from which success cannot be reached: ``start``
    (one value, below the return of every episode from the start), ``local`` (entering it
    returns ``DEAD_MARGIN`` less than idling to the horizon from the state it is entered
    from) or ``auto`` (``local`` with the time-to-go bound or with GAPS, ``start`` with the
    exact table and the other learners; config.json records which): docs/rewards.md,
    "togo"."""
    order: bool = like(RewardParams, "order")
    """Keep the order of outcomes (docs/rewards.md): when the reward has a shaping term of
    ours (``phi``, ``Jw``, ``robustness``) or the learner a step cost, the ``original``
    term pays ``+K_s`` / ``-K_t`` instead of ``+-C`` (derived from C, the step cost, the
    horizon, the discount and the other terms' bounds), so that entering the trap is worse
    than idling to the horizon and any success better. Off by default for now: on the paper
    task it lowers the default recipe from 91 % to 77 % optimal (docs/learning.md). The
    paper's rewards without a step cost always pay C."""


OBSERVATION_AUTO = "auto"
CLOCK_TABLE_BYTES = 64 << 20   # auto keeps the clock while a seed's policy tables fit this


def parse_observation_setting(text: str) -> tuple[bool, bool] | None:
    """The setting's text: ``auto``, or an observation of :func:`parse_observation`."""
    return None if text == OBSERVATION_AUTO else parse_observation(text)


@dataclass(frozen=True)
class ObservationSettings:
    """What each agent observes."""

    terms: str = knob(OBSERVATION_AUTO, flat="observation", parse=parse_observation_setting,
                      before="vertex", flag="--observation",
                      help="What each agent observes: vertex (the paper's), plus +services "
                      "(its own finished services) and/or +clock (the step; clock/c: in units "
                      "of c steps); auto: vertex+services+clock where its policy tables are "
                      "small enough, else a coarser clock", complete="observation")
    """What each agent observes at deployment and in training: ``vertex`` (the paper's
    O_i = V_i), plus ``+services`` (its own finished services) and/or ``+clock`` (the step
    number); docs/learning.md, "Observations". ``auto`` (the default) is
    ``vertex+services+clock`` where the clocked policy tables take at most
    ``CLOCK_TABLE_BYTES`` per seed (every suite task), else the same codes hashed into the
    clock in units of the fewest steps that fit (``+clock/c``; a team of 6-12 robots on a
    big grid: the clock multiplies the tables by the horizon), and ``vertex+services`` for
    a learner without shared clock tables (GAPS); the run's config.json records what it
    resolved to."""


@dataclass(frozen=True)
class GraphConfig:
    """The policy graphs of the learners that read them (GAPS, PPO). The defaults here are
    the only ones (tests/test_defaults.py)."""

    memory: int = knob(1, ge=1, flag="--memory", help="Memory nodes M of the policy graphs")
    """Memory nodes M of each agent's policy graph (the paper: 10; the default recipe: 1,
    its observation has a clock). Node 0 is the first."""
    tau: float = knob(1.0, gt=0, flag="--tau",
                      help="Boltzmann temperature of the policy graphs (PPO: at the start)")
    """Boltzmann temperature of the policy graphs: probabilities are softmax(theta / tau)
    (the paper: 1)."""


def resolve_observation(cfg: Any, world: Any) -> Any:
    """``cfg`` with an ``auto`` observation resolved for ``world`` (anything else as it
    is): ``vertex+services+clock`` where one seed's policy tables with the clock (40 bytes
    x agents x memory x observations x (actions + memory), as the preflight counts them)
    take at most ``CLOCK_TABLE_BYTES``; else ``vertex+services+clock/c`` with the least
    ``c`` (steps per clock value) whose tables fit, and ``vertex+services`` where fewer
    than two clock values would; ``vertex+services`` for a learner whose ``clock`` is
    false (GAPS: its tables learn every clock value apart)."""
    if cfg.observation.terms != OBSERVATION_AUTO:
        return cfg
    if not cfg.algorithm.clock:   # a learner whose tables share nothing across the steps
        return dataclasses.replace(cfg, observation=dataclasses.replace(
            cfg.observation, terms="vertex+services"))
    from ..game.env import num_observations
    from ..product.dynamics import num_actions

    n = len(world.agents)
    A = max(num_actions(world, i) for i in range(n))
    M = cfg.graph.memory
    per_row = 40 * n * M * (A + M)   # one observation's rows of one seed's tables
    terms = DEFAULT_OBSERVATION
    if per_row * num_observations(world, DEFAULT_OBSERVATION) > CLOCK_TABLE_BYTES:
        # the clock in units of c steps, the least c whose tables fit (at least two clock
        # values, else no clock)
        plain = num_observations(world, "vertex+services")
        values = CLOCK_TABLE_BYTES // (per_row * plain)   # clock values that fit
        H = int(world.horizon)
        every = -(-H // max(1, values))
        terms = (f"vertex+services+clock/{every}" if values >= 2 and every < H
                 else "vertex+services")
    return dataclasses.replace(cfg, observation=dataclasses.replace(cfg.observation,
                                                                    terms=terms))


def resolve_settings(cfg: Any, game: Any) -> Any:
    """``cfg`` with its ``auto`` settings resolved for ``game`` as a training resolves
    them (:func:`resolve_observation`, :func:`resolve_togo`, :func:`resolve_lambda`)."""
    return resolve_lambda(resolve_togo(resolve_observation(cfg, game.world), game))


def resolve_lambda(cfg: Any) -> Any:
    """``cfg`` with its learner's settings that are decided per task resolved
    (:meth:`~tltlc.learn.algos.base.Algorithm.resolved`: PPO's unset ``ppo_lambda``,
    GAPS's unset ``gaps_lambda``),
    knowing whether the ``togo`` reward uses the bound (``cfg.reward.togo`` resolved
    first)."""
    togo = "togo" in parse_reward(cfg.reward.terms)
    bound = togo and cfg.reward.togo == "bound"
    learner = cfg.algorithm.resolved(cfg.learner, bound, togo)
    return cfg if learner is cfg.learner else dataclasses.replace(cfg, learner=learner)


def resolve_togo(cfg: Any, game: Any) -> Any:
    """``cfg`` with ``togo: auto`` resolved for ``game`` (a :class:`~tltlc.learn.runs.Game`):
    ``exact`` where the planner's table certainly fits, else ``bound``
    (:func:`tltlc.product.togo.togo_kind`), and ``togo_dead: auto`` (the learner's
    ``togo_dead`` if it has one, GAPS's ``local``; else ``local`` with the bound and
    ``start`` with the exact table), so that config.json records what the run used;
    unchanged without the ``togo`` reward."""
    if "togo" not in parse_reward(cfg.reward.terms):
        return cfg
    from ..game.rewards import dead_mode
    from ..product.togo import togo_kind

    kind = cfg.reward.togo
    if kind == "auto":
        kind = togo_kind(game.world, game.fspa, "auto")
    dead = dead_mode(cfg.reward.togo_dead, kind, cfg.algorithm.togo_dead)
    if (kind, dead) == (cfg.reward.togo, cfg.reward.togo_dead):
        return cfg
    return dataclasses.replace(cfg, reward=dataclasses.replace(cfg.reward, togo=kind,
                                                               togo_dead=dead))
