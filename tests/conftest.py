"""Shared fixtures: the paper example's files and its world."""

from __future__ import annotations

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
