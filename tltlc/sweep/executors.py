"""Where a sweep's units of work run: the executors of :func:`tltlc.learn.train.train`.

``train(..., executors=factory)`` calls ``factory(k)`` once per run for the executors of its
``k`` seed ranges (one each) and shuts them down when the run ends. The local executor (the
default) is a one-process pool per range on this machine
(:func:`tltlc.learn.shards.local_executor`); Ray's is
:func:`tltlc.learn.ray_executor.ray_executors`, imported only when asked for, since Ray is
an optional extra (``pip install 'tltlc[ray]'``).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from concurrent.futures import Executor

from ..learn.config import ConfigError
from ..learn.shards import local_executor

EXECUTORS = ("local", "ray")
RAY_MODULE = "tltlc.learn.ray_executor"
RAY_HINT = "install the Ray extra: pip install 'tltlc[ray]'"

Factory = Callable[[int], list[Executor]]


def local_executors(k: int) -> list[Executor]:
    """One local worker process per seed range."""
    return [local_executor() for _ in range(k)]


def executors_for(executor: str, address: str | None = None,
                  cpus_per_unit: float | None = None, *, check_only: bool = False) -> Factory:
    """The executor factory of ``--executor EXECUTOR [--address ADDR] [--cpus-per-unit N]``.

    ``address`` and ``cpus_per_unit`` apply to Ray only (``cpus_per_unit`` default 1). A
    missing Ray (or a tltlc without its Ray executor) is a one-line :class:`ConfigError`
    with the hint to install the extra. ``check_only`` checks the arguments and returns
    the local factory without connecting anywhere."""
    if executor not in EXECUTORS:
        raise ConfigError(f"unknown executor {executor!r}", key="--executor",
                          hint="--executor is local (this machine, the default) or ray")
    if cpus_per_unit is not None and not cpus_per_unit > 0:
        raise ConfigError(f"must be a positive number of CPUs, got {cpus_per_unit}",
                          key="--cpus-per-unit", hint="e.g. --cpus-per-unit 1")
    if executor == "local":
        for flag, value in (("--address", address), ("--cpus-per-unit", cpus_per_unit)):
            if value is not None:
                raise ConfigError("applies to --executor ray, not to the local executor",
                                  key=flag, hint="add --executor ray, or leave it out (the "
                                  "local executor runs one process per shard)")
        return local_executors
    if check_only:
        return local_executors
    try:
        module = importlib.import_module(RAY_MODULE)
    except ModuleNotFoundError as exc:
        if exc.name is None or not (exc.name == "ray" or exc.name.startswith("ray.")
                                    or RAY_MODULE.startswith(exc.name)):
            raise
        what = "Ray is not installed" if exc.name and exc.name.startswith("ray") else \
            "this tltlc has no Ray executor"
        raise ConfigError(f"--executor ray: {what}", hint=RAY_HINT) from None
    factory = getattr(module, "ray_executors", None)
    if factory is None:
        raise ConfigError("--executor ray: this tltlc has no Ray executor", hint=RAY_HINT)
    made: Factory = factory(address, 1.0 if cpus_per_unit is None else float(cpus_per_unit))
    return made
