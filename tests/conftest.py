"""Shared fixtures: the paper example's files and its world; a private cache folder."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from tltlc.world.load import load_world
from tltlc.world.model import World

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "specs" / "paper"


@pytest.fixture(scope="module")
def world() -> World:
    """The paper world (specs/paper/world.yaml); modules may override it."""
    return load_world(PAPER / "world.yaml")


@pytest.fixture(autouse=True, scope="session")
def _private_user_dirs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """The suite's own cache folder (the Ray workers' input cache, tltlc.learn.inputs),
    for every test and every process it starts, so that a run of the tests neither reads
    nor fills the user's ~/.cache/tltlc. A test that sets XDG_CACHE_HOME itself wins."""
    old = os.environ.get("XDG_CACHE_HOME")
    cache = tmp_path_factory.mktemp("xdg-cache")
    cache.chmod(0o700)
    os.environ["XDG_CACHE_HOME"] = str(cache)
    yield
    if old is None:
        os.environ.pop("XDG_CACHE_HOME", None)
    else:
        os.environ["XDG_CACHE_HOME"] = old


SLOW_TESTS = Path(__file__).resolve().parent / "slow_tests.txt"


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "slow: left out by `make test-fast` "
                            "(pytest -m 'not slow'); listed in tests/slow_tests.txt")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark `slow` the modules and test functions that tests/slow_tests.txt lists."""
    names = {line.split("#")[0].strip() for line in SLOW_TESTS.read_text().splitlines()}
    here = SLOW_TESTS.parent
    for item in items:
        try:
            module = item.path.relative_to(here).as_posix()
        except ValueError:
            continue
        if module in names or f"{module}::{getattr(item, 'originalname', item.name)}" in names:
            item.add_marker(pytest.mark.slow)
