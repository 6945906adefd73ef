"""What a learner tells the runtime about itself, and the registry of learners.

A learner is one module of :mod:`tltlc.learn.algos`: its ``Config`` dataclass (its own
settings, declared with :func:`~tltlc.knobs.knob`), its learner class (the
:class:`~tltlc.learn.learner.Learner` protocol) and one :class:`Algorithm`, registered with
:func:`register`. The runtime (training loop, run files, evaluation, preflight,
diagnostics, the command line) asks the algorithm of a configuration
(``cfg.algorithm``) and never branches on a learner's name; docs/architecture.md, "How to
add a learner".
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar

from ...schema import Array

if TYPE_CHECKING:   # (no import at run time: these modules import the registry)
    import numpy as np

    from ..config import TrainConfig
    from ..learner import Learner
    from ..policy_graph import Controllers
    from ..preflight import Part, Sizes


class Algorithm:
    """The descriptor of one learner (subclass it; register an instance).

    Class attributes: ``name`` (``algo`` in train.yaml), ``title`` (in messages: "PPO"),
    ``Config`` (its settings' dataclass; its instances are ``cfg.learner``), ``prefix``
    (the flat name of a setting without its own ``flat``: ``prefix + field``), ``reads``
    (the shared setting groups it reads besides the run, the reward and the observation:
    ``("graph",)`` for policy graphs), ``policy_members`` (its parameters in policy.npz:
    name -> :class:`~tltlc.schema.Array`, checked by :mod:`tltlc.learn.runs`), ``shared_keys`` (its
    state arrays that are one per run, not per seed), ``loss_per_update`` (its curves'
    ``loss`` is one value per update, the same in the update's episodes: metrics.csv then
    shows a window's last), ``recorded_always`` (run format 2 records its settings in the
    config.json of every run, whatever its learner: true only for the learners of that
    format, so that their runs keep their ids), ``default`` (the learner of a configuration
    without ``algo``: one learner says so), ``presets`` (named sets of its flat settings,
    ``preset: NAME`` or ``--preset NAME``: under the file's and the flags' own; a name
    two learners give is the first's), ``clock`` (``observation: auto`` may add the clock:
    false for a learner that would learn every clock value apart), ``togo_dead`` (what
    ``togo_dead: auto`` is for this learner; None: by the time-to-go, ``local`` with the
    bound and ``start`` with the exact table), ``trainable`` (false: a policy written by
    another command, e.g. the plan replay; ``tltlc train`` refuses it before it writes
    anything, with the message of :meth:`build`)."""

    name: ClassVar[str]
    title: ClassVar[str]
    Config: ClassVar[type]
    prefix: ClassVar[str] = ""
    reads: ClassVar[tuple[str, ...]] = ()
    policy_members: ClassVar[dict[str, Array]] = {}
    shared_keys: ClassVar[tuple[str, ...]] = ()
    loss_per_update: ClassVar[bool] = False
    recorded_always: ClassVar[bool] = False
    default: ClassVar[bool] = False
    presets: ClassVar[dict[str, dict[str, Any]]] = {}
    clock: ClassVar[bool] = True
    togo_dead: ClassVar[str | None] = None
    trainable: ClassVar[bool] = True

    def build(self, cfg: TrainConfig, num_actions: np.ndarray, num_observations: int,
              horizon: int, final: np.ndarray, period: int) -> Learner:
        """The learner of ``cfg`` for its seeds (``num_observations``: observations per
        agent; ``period``: with a clock in them, the observations per step, else 0)."""
        raise NotImplementedError

    def rounds(self, cfg: TrainConfig) -> int:
        """Episodes per seed between two updates."""
        return 1

    def discount(self, cfg: TrainConfig) -> float:
        """The learner's discount (also the gamma of the ``phi`` reward term)."""
        return float(cfg.learner.gamma)

    def step_cost(self, cfg: TrainConfig) -> float:
        """The cost the environment charges each agent per step played (0: none)."""
        return 0.0

    def resolved(self, learner: Any, bound: bool, togo: bool) -> Any:
        """The learner's settings with those decided per task resolved (``togo``: the
        reward has the ``togo`` term; ``bound``: it uses the time-to-go bound); as they are
        by default."""
        return learner

    def problems(self, cfg: TrainConfig) -> list[tuple[str, str, str | None]]:
        """What the settings' own bounds cannot say: ``(setting, message, hint)``."""
        return []

    def controllers(self, policy: dict[str, np.ndarray]) -> Controllers:
        """The deployed controllers of a policy.npz of this learner."""
        raise NotImplementedError

    def memory_parts(self, cfg: TrainConfig, sizes: Sizes) -> list[Part]:
        """Its big arrays in a training of ``cfg`` (:mod:`tltlc.learn.preflight`)."""
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"<algorithm {self.name}>"


_REGISTRY: dict[str, Algorithm] = {}


def register(algorithm: Algorithm) -> Algorithm:
    """Add a learner (its name must be new; its settings are checked by
    :mod:`tltlc.learn.config` when the flat settings are next built)."""
    if algorithm.name in _REGISTRY and _REGISTRY[algorithm.name] is not algorithm:
        raise ValueError(f"a learner named {algorithm.name!r} is already registered")
    _REGISTRY[algorithm.name] = algorithm
    _changed()
    return algorithm


def unregister(name: str) -> None:
    """Remove a learner (tests that register a toy one)."""
    _REGISTRY.pop(name, None)
    _changed()


_LISTENERS: list[Any] = []


def on_change(callback: Any) -> None:
    """Call ``callback()`` whenever a learner is registered or removed (the flat settings
    are derived from the registry and rebuilt then)."""
    _LISTENERS.append(callback)


def _changed() -> None:
    for callback in _LISTENERS:
        callback()


def algorithms() -> dict[str, Algorithm]:
    """The registered learners: the default first, then in the order they registered."""
    return dict(sorted(_REGISTRY.items(), key=lambda kv: not kv[1].default))


def algorithm(name: str) -> Algorithm | None:
    """The learner called ``name``, or None."""
    return _REGISTRY.get(name)
