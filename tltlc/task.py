"""One task loader: a spec file and a world file (and weights) -> a compiled :class:`Task`.

Every command that needs "the task" builds it here, and only here: ``compile``, ``check``,
``plan``, ``train``, ``evaluate``, ``render world --run``, :func:`tltlc.game.env.make_env`
and the PettingZoo adapter. In that order, it reads the spec and parses it, reads the world,
checks every atom of the spec against the world (errors point into the spec), compiles the
automaton, reads the weights and computes the energy. It also records the sha256 of every
input, which a run folder keeps so that :func:`changed_inputs` can later tell whether the
files a run was trained on have changed.

The energy over the edges the world can take (``energy.world.json``, the ``Jw`` and ``phi``
rewards) needs a world search that can be expensive, so :meth:`Task.world_energy` computes
it only when a caller asks, once per bound.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .artifacts import json_bytes, read_source, sha256_bytes
from .automata.energy import Energy, Weights, energy, load_weights
from .automata.fspa import DEFAULT_MAX_STATES as DEFAULT_FSPA_MAX_STATES
from .automata.fspa import Fspa
from .automata.serialize import fspa_json
from .errors import ArtifactError, PlanError
from .logic.parse import parse_formula, parse_spec
from .logic.syntax import Spec
from .product.limits import DEFAULT_MAX_STATES
from .world.model import World

if TYPE_CHECKING:
    from .automata.product import ProductFspa
    from .world.predicates import BoundPredicates

# The world side (yaml, numpy, the product search) is imported inside the functions that
# need a world: `tltlc compile SPEC` without a world must not pay for numpy (about 60 ms
# of a ~270 ms call, measured with `python -X importtime`) or yaml.


def decomposed_world_error(fspa: ProductFspa) -> PlanError:
    """Why the world energy Jw (a world search over one automaton) has no table for a
    decomposed automaton."""
    return PlanError("the world energy Jw searches the monolithic automaton; this spec's "
                     f"automaton is decomposed into {len(fspa.components)} components",
                     hint="use a reward without Jw and phi (the default original+togo), or "
                     "compile with --decompose never")


def fspa_sha256(fspa: Fspa | ProductFspa) -> str:
    """sha256 of the automaton itself (the ``fspa.json`` content without its source path
    and tltlc version), so that it does not depend on where the spec lives."""
    obj = fspa_json(fspa, "", "")
    obj.pop("source")
    obj.pop("tltlc_version")
    return sha256_bytes(json_bytes(obj))


@dataclass(frozen=True)
class Task:
    """A spec compiled against a world: everything the later stages read.

    ``world`` and ``predicates`` are None for a task loaded without a world (``tltlc compile``
    of a spec alone); else ``predicates`` are the automaton's predicates bound to the world,
    once, in ``fspa.predicates`` order: the searches, the planner and the env take them from
    here instead of binding them again. ``sha256`` holds the inputs' hashes: ``spec`` (its
    text), ``fspa`` (:func:`fspa_sha256`), ``world`` and ``weights`` (the files' bytes) where
    given."""

    spec: Spec
    text: str
    spec_path: str
    fspa: Fspa | ProductFspa  # (a decomposed automaton: tltlc.automata.product)
    weights: Weights
    energy: Energy
    sha256: dict[str, str]
    world: World | None = None
    world_path: str | None = None
    world_bytes: bytes | None = None
    predicates: BoundPredicates | None = None
    _world_energy: dict[int, Energy | PlanError] = field(default_factory=dict, repr=False,
                                                         compare=False)

    def need_world(self) -> World:
        if self.world is None:  # pragma: no cover - callers load a world first
            raise ArtifactError("this command needs a world", hint="pass --world WORLD")
        return self.world

    def world_energy(self, max_states: int = DEFAULT_MAX_STATES, *,
                     edges: frozenset[tuple[int, int]] | PlanError | None = None) -> Energy:
        """J over the FSPA edges the world can take within the horizon (computed once per
        bound; raises :class:`~tltlc.errors.PlanError` past ``max_states``).

        ``edges``, where already known (the run set-up cache, :mod:`tltlc.learn.setup_cache`),
        are those edges (:func:`~tltlc.product.reach.world_edges` of this bound) or the
        :class:`~tltlc.errors.PlanError` their search raised: J is then computed from them,
        or that error kept and raised, without the world search."""
        from .product.reach import world_energy

        if not isinstance(self.fspa, Fspa):
            raise decomposed_world_error(self.fspa)
        if max_states not in self._world_energy:
            if isinstance(edges, PlanError):
                self._world_energy[max_states] = edges
            else:
                self._world_energy[max_states] = world_energy(
                    self.need_world(), self.fspa, self.weights, max_states=max_states,
                    edges=edges, predicates=self.predicates)
        known = self._world_energy[max_states]
        if isinstance(known, PlanError):
            raise known
        return known

    @functools.cached_property
    def final(self) -> Any:
        """numpy bool ``[Q]``: the automaton's final states."""
        import numpy as np

        if not isinstance(self.fspa, Fspa):
            return self.fspa.final_mask
        return np.array([s.final for s in self.fspa.states])

    @functools.cached_property
    def trap(self) -> Any:
        """numpy bool ``[Q]``: the automaton's trap state (at most one True)."""
        import numpy as np

        if not isinstance(self.fspa, Fspa):
            return self.fspa.trap_mask
        return np.array([s.trap for s in self.fspa.states])

    @functools.cached_property
    def num_actions(self) -> Any:
        """numpy int64 ``[n]``: each agent's number of actions."""
        import numpy as np

        from .product.dynamics import num_actions

        w = self.need_world()
        return np.array([num_actions(w, i) for i in range(len(w.agents))], dtype=np.int64)


def _read_bytes(path: str | Path, what: str) -> bytes:
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise ArtifactError(f"{path}: no such {what} file", hint="check the path") from None
    except (OSError, ValueError) as exc:
        raise ArtifactError(f"{path}: cannot read ({getattr(exc, 'strerror', exc)})") from None


def task_from_text(text: str, spec_path: str, world: str | Path | None = None,
                   weights: str | Path | None = None, *,
                   fspa_max_states: int = DEFAULT_FSPA_MAX_STATES,
                   formula: bool = False, decompose: str = "auto") -> Task:
    """The task of a spec given as text (``spec_path`` names it in messages); with
    ``formula``, the text is one formula, without definitions or ``spec`` keyword
    (``tltlc compile -f``). ``decompose``: ``auto``, ``never`` or ``always``, whether the
    automaton is the product of the conjuncts' automata (:mod:`tltlc.automata.product`)."""
    spec = (Spec(parse_formula(text, spec_path), (), spec_path, text) if formula
            else parse_spec(text, spec_path))
    w = bound = wbytes = None
    if world is not None:
        from .world.load import load_world
        from .world.predicates import bind_atoms, check_spec_against_world

        w = load_world(world)
        bound = check_spec_against_world(spec, w, spec_path=spec_path)
    from .automata.product import compile_spec, product_energy

    fspa = compile_spec(spec.formula, decompose, max_states=fspa_max_states)
    if w is not None and bound is not None and tuple(bound.names) != tuple(fspa.predicates):
        bound = bind_atoms(fspa.predicate_nodes, w, fspa.predicates)  # pragma: no cover
    if weights is not None and not isinstance(fspa, Fspa):
        raise ArtifactError(f"{weights}: edge weights name the edges of one automaton; this "
                            f"spec's automaton is decomposed into {len(fspa.components)} "
                            "components", hint="compile with --decompose never to weigh its "
                            "edges, or leave out --weights")
    wts = (load_weights(Path(weights), fspa) if weights is not None and isinstance(fspa, Fspa)
           else Weights())
    sha = {"spec": sha256_bytes(text.encode("utf-8"))}
    if world is not None:
        wbytes = _read_bytes(world, "world")
        sha["world"] = sha256_bytes(wbytes)
    sha["fspa"] = fspa_sha256(fspa)
    if weights is not None:
        sha["weights"] = sha256_bytes(_read_bytes(weights, "weights"))
    en = product_energy(fspa) if not isinstance(fspa, Fspa) else energy(fspa, wts)
    return Task(spec, text, spec_path, fspa, wts, en, sha, w,
                None if world is None else str(world), wbytes, bound)


def load_task(spec: str | Path, world: str | Path | None = None,
              weights: str | Path | None = None, *, stdin_text: str | None = None,
              fspa_max_states: int = DEFAULT_FSPA_MAX_STATES, decompose: str = "auto") -> Task:
    """The task of the spec file ``spec`` (``-``: ``stdin_text``) in ``world``."""
    text, shown = read_source(str(spec), stdin_text)
    return task_from_text(text, shown, world, weights, fspa_max_states=fspa_max_states,
                          decompose=decompose)


def changed_inputs(recorded: Mapping[str, str], current: Mapping[str, str]) -> list[str]:
    """The inputs (``spec``, ``world``, ``fspa``, ``weights``) whose hash in ``recorded``
    (a run's ``config.json``) differs from ``current`` (a freshly loaded
    :attr:`Task.sha256`): empty when nothing changed."""
    return [what for what, sha in recorded.items() if current.get(what) != sha]


def input_sha256(what: str, path: str | Path) -> str:
    """The sha256 a run records for its input ``what`` (``spec``: the file's text,
    ``world`` and ``weights``: its bytes), read from ``path``."""
    if what == "spec":
        if str(path) == "-":
            raise ArtifactError("a trained run's spec is read from a file, not from stdin (-)",
                                hint="pass the spec file's path with --spec SPEC")
        text, _ = read_source(str(path))
        return sha256_bytes(text.encode("utf-8"))
    if str(path) == "-":
        raise ArtifactError(f"a trained run's {what} is read from a file, not from stdin (-)",
                            hint=f"pass the {what} file's path with --{what} FILE")
    return sha256_bytes(_read_bytes(path, what))


def check_given_input(what: str, path: str | Path, recorded: Mapping[str, str],
                      run: str) -> None:
    """Refuse ``path`` as the ``what`` file of the run ``run`` unless its hash is the one the
    run recorded (``recorded``: the ``sha256`` of its ``config.json``)."""
    sha = recorded.get(what)
    if sha is None:
        raise ArtifactError(f"{run}: the run records no {what} hash to check {path} against",
                            hint=f"leave out --{what}")
    if input_sha256(what, path) != sha:
        raise ArtifactError(f"{path}: not the {what} file the run {run} was trained on "
                            f"(its sha256 differs from the one in {run}/config.json)",
                            hint=f"pass the {what} file the run was trained on, unchanged")
