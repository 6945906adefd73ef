"""A run's input files travel by value with its work units (tltlc/learn/inputs.py): a worker
that never had the driver's files trains exactly as one that has them."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest

from tltlc.errors import TltlcError
from tltlc.learn.config import TrainConfig
from tltlc.learn.inputs import KEY, cache_dir, resolved, with_inputs
from tltlc.learn.shards import ShardState, run_unit

PAPER = Path(__file__).resolve().parent.parent / "specs" / "paper"


@pytest.fixture
def private_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "workertmp"))
    (tmp_path / "workertmp").mkdir()
    return tmp_path


def settings_in(folder: Path) -> dict:
    folder.mkdir()
    for name in ("spec.tltl", "world.yaml"):
        shutil.copy(PAPER / name, folder / name)
    return TrainConfig.of(spec=str(folder / "spec.tltl"), world=str(folder / "world.yaml"),
                       seeds=3, episodes=16).to_json()


def test_the_copies_hold_the_bytes_and_the_names(private_tmp: Path):
    plain = settings_in(private_tmp / "driver")
    wire = with_inputs(plain)
    assert set(wire[KEY]) == {"spec", "world"}
    local = resolved(wire)
    assert KEY not in local and set(local) == set(plain)
    for key in ("spec", "world"):
        assert Path(local[key]).read_bytes() == Path(plain[key]).read_bytes()
        assert Path(local[key]).name == Path(plain[key]).name
        assert Path(local[key]).is_relative_to(cache_dir())
    assert resolved(wire) == local               # written once, found again
    assert resolved(plain) is plain              # nothing sent: the paths as they are


def test_a_worker_without_the_files_trains_the_same(private_tmp: Path):
    plain = settings_in(private_tmp / "driver")
    wire = with_inputs(plain)
    a = run_unit(plain, 0, 3, ShardState(0), 16)
    shutil.rmtree(private_tmp / "driver")        # a node that never had the driver's files
    b = run_unit(wire, 0, 3, ShardState(0), 16)
    assert a.steps == b.steps
    for key in a.curves:
        np.testing.assert_array_equal(a.curves[key], b.curves[key])
    assert a.state.params is not None and b.state.params is not None
    for key in a.state.params:
        np.testing.assert_array_equal(a.state.params[key], b.state.params[key])
    with pytest.raises(TltlcError, match="spec.tltl"):   # without the bytes it could not
        run_unit({**plain, "gamma": 0.98}, 0, 3, ShardState(0), 16)
