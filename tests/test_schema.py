"""The positioned YAML layer and the declarative schemas, across the three YAML readers:
world files, train.yaml and weights files (tltlc.positioned, tltlc.schema).

Expected lines and messages are written down by hand from the inputs below.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import pytest

from tltlc.errors import ArtifactError, TltlcError, WorldError
from tltlc.learn.config import SCHEMA as CONFIG_SCHEMA
from tltlc.learn.config import ConfigError, TrainConfig, load_config
from tltlc.schema import (
    Boolean,
    Enum,
    Integer,
    Mismatch,
    Nullable,
    Number,
    String,
    of_hint,
    record_of,
)
from tltlc.world import schema as world_schema
from tltlc.world.load import load_world_text

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "specs" / "paper" / "spec.tltl"
PAPER = ROOT / "specs" / "paper" / "world.yaml"
COMMITTED = ROOT / "tltlc" / "schemas" / "world.schema.json"


# ------------------------------------------------------------ the world JSON Schema


def test_committed_world_schema_is_the_generated_one() -> None:
    """tltlc/schemas/world.schema.json is generated from tltlc/world/schema.py: regenerate
    it with `python -m tltlc.world.schema` after editing the table."""
    assert COMMITTED.read_text(encoding="utf-8") == world_schema.json_schema_text(), (
        "tltlc/schemas/world.schema.json is stale: run `python -m tltlc.world.schema`")


def test_the_schema_check_can_fail(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A table that differs from the committed file is caught: by the comparison above
    and by `python -m tltlc.world.schema --check`."""
    fields = dict(world_schema.WORLD.fields)
    fields["horizon"] = dataclasses.replace(fields["horizon"], type=Integer(minimum=2))
    changed = dataclasses.replace(world_schema.SCHEMA, root=world_schema.Record(fields))
    text = world_schema.json_schema_text(changed)
    assert text != COMMITTED.read_text(encoding="utf-8")
    assert json.loads(text)["properties"]["horizon"] == {"type": "integer", "minimum": 2}

    stale = tmp_path / "world.schema.json"
    stale.write_text(text, encoding="utf-8")
    monkeypatch.setattr(world_schema, "PATH", stale)
    assert world_schema.main(["--check"]) == 1
    assert world_schema.main([]) == 0  # regenerates the file
    assert stale.read_text(encoding="utf-8") == world_schema.json_schema_text()
    assert world_schema.main(["--check"]) == 0


def test_schema_check_entry_point() -> None:
    proc = subprocess.run([sys.executable, "-m", "tltlc.world.schema", "--check"],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr


def test_generated_schema_says_what_the_loader_checks() -> None:
    schema = world_schema.json_schema()
    assert schema["required"] == ["format", "version", "graph", "requests", "agents",
                                  "horizon"]
    assert list(schema["properties"]) == ["format", "version", "name", "graph", "requests",
                                          "agents", "horizon", "actions", "constants",
                                          "dynamics", "zones"]
    assert schema["properties"]["dynamics"]["properties"]["slip"] == {
        "type": "number", "minimum": 0, "exclusiveMaximum": 1, "default": 0.0,
        "description": world_schema.DYNAMICS.fields["slip"].description}
    assert schema["$defs"]["request"]["properties"]["serve"] == {
        "enum": ["all", "any"], "default": "all",
        "description": world_schema.REQUEST.fields["serve"].description}
    assert schema["properties"]["horizon"] == {"type": "integer", "minimum": 1,
                                               "maximum": world_schema.MAX_HORIZON}
    assert schema["properties"]["actions"] == {"enum": ["neighbors", "vertices"],
                                               "default": "neighbors"}
    assert schema["properties"]["constants"]["properties"]["go"]["default"] == 0.5
    name = schema["$defs"]["name"]
    assert name["pattern"] == "^[A-Za-z_][A-Za-z0-9_]*$"
    assert set(name["not"]["enum"]) == world_schema.KEYWORDS


@pytest.mark.parametrize("key", world_schema.WORLD.required)
def test_every_required_key_of_the_table_is_required_by_the_loader(key: str) -> None:
    text = PAPER.read_text(encoding="utf-8")
    lines = text.split("\n")
    start = next(i for i, ln in enumerate(lines) if ln.startswith(key + ":"))
    end = next(i for i in range(start + 1, len(lines) + 1)
               if i == len(lines) or (lines[i] and not lines[i][0].isspace()))
    with pytest.raises(WorldError) as info:
        load_world_text("\n".join(lines[:start] + lines[end:]), "w.yaml")
    assert info.value.message == f"top level: missing key {key!r}"


def test_the_loader_allows_exactly_the_keys_of_the_table() -> None:
    with pytest.raises(WorldError) as info:
        load_world_text(PAPER.read_text(encoding="utf-8") + "horizn: 3\n", "w.yaml")
    assert info.value.message == "horizn: unknown key 'horizn'"
    assert info.value.hint is not None
    assert info.value.hint.endswith(", ".join(world_schema.WORLD.fields))


# ------------------------------------------------------------------ the weights file


def compile_with_weights(tmp_path: Path, text: str) -> subprocess.CompletedProcess[str]:
    (tmp_path / "w.yaml").write_text(text, encoding="utf-8")
    return subprocess.run([sys.executable, "-m", "tltlc", "compile", str(SPEC), "-o", "out",
                           "--weights", "w.yaml"], capture_output=True, text=True,
                          cwd=tmp_path)


def test_weights_error_shows_its_line_through_the_cli(tmp_path: Path) -> None:
    proc = compile_with_weights(
        tmp_path, "default: 1\nedges:\n  - {source: 10, target: 11, weight: 2}\n"
                  "  - source: 10\n    target: 11\n    weight: -1\n")
    assert proc.returncode == 2
    first, hint = proc.stderr.splitlines()
    assert first == "w.yaml:6: error: edges[1].weight: expected a positive number, got -1"
    assert hint.startswith("hint: ") and "Traceback" not in proc.stderr


@pytest.mark.parametrize(("text", "line", "headline"), [
    ("default: 0\n", 1, "default: expected a positive number, got 0"),
    ("# weights\ndefault: true\n", 2, "default: expected a positive number, got the boolean "
     "true"),
    ("edges:\n  - {source: 0, target: 11, weight: 2}\n", 2,
     "edges[0]: the FSPA has no edge 0 -> 11 between distinct states"),
    ("edges:\n  - {source: 10, target: 11}\n", 2, "edges[0]: missing key 'weight'"),
    ("edges:\n\n  - {source: [9], target: 11, weight: 2}\n", 3,
     "edges[0].source: expected a state id (an integer), got a list"),
    ("edges: {source: 10, target: 11, weight: 2}\n", 1,
     "edges: expected a list of edges, got a mapping"),
    ("default: 2\n\ndefaults: 2\n", 3, "defaults: unknown key 'defaults'"),
    ("default: 2\ndefault: 3\n", 2, "top level: duplicate key 'default' (first on line 1)"),
    ("- 1\n", 1, "top level: expected a mapping (a weights file), got a list"),
    ("edges: [\n  {source: 0\n", 3, "invalid YAML: expected ',' or '}', but got '<stream end>'"),
])
def test_weights_errors_are_located(tmp_path: Path, text: str, line: int,
                                    headline: str) -> None:
    from tltlc.automata.energy import load_weights
    from tltlc.compile import compile_text

    fspa = compile_text(SPEC.read_text(encoding="utf-8"), str(SPEC)).fspa
    path = tmp_path / "w.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ArtifactError) as info:
        load_weights(path, fspa)
    err = info.value
    assert err.exit_code == 2 and err.location is not None
    assert (err.location.path, err.location.line) == (str(path), line)
    first, hint = err.render().split("\n")
    assert first == f"{path}:{line}: error: {headline}"
    assert hint.startswith("hint: ")


def test_weights_load_as_before(tmp_path: Path) -> None:
    from tltlc.automata.energy import Weights, load_weights
    from tltlc.compile import compile_text

    fspa = compile_text(SPEC.read_text(encoding="utf-8"), str(SPEC)).fspa
    path = tmp_path / "w.yaml"
    for text in ("", "# nothing\n", "{}\n", "edges:\n", "edges: []\n", "default: 1\n"):
        path.write_text(text, encoding="utf-8")
        assert load_weights(path, fspa) == Weights()
    path.write_text("default: 2\nedges:\n  - {source: 10, target: 11, weight: 5}\n",
                    encoding="utf-8")
    w = load_weights(path, fspa)
    assert w == Weights(2.0, {(10, 11): 5.0})
    assert isinstance(w.default, float) and isinstance(w.edges[(10, 11)], float)


# ------------------------------------------------------------------------ train.yaml


@pytest.mark.parametrize(("setting", "headline"), [
    ("seeds: true", "seeds: expected an integer, got the boolean true"),
    ("seeds: 1.5", "seeds: expected an integer, got the number 1.5"),
    ('gamma: "x"', "gamma: expected a number, got the string 'x'"),
    ("gamma: .nan", "gamma: expected a finite number, got .nan"),
    ("weights: 3", "weights: expected a non-empty string or nothing (null), got the integer 3"),
    ("spec: ''", "spec: expected a non-empty string, got the string ''"),
])
def test_train_yaml_type_errors_are_declarative(tmp_path: Path, setting: str,
                                                headline: str) -> None:
    path = tmp_path / "train.yaml"
    key = setting.split(":")[0]
    base = "" if key == "spec" else "spec: a\n"
    path.write_text(f"# a run\n{base}world: b\n\n{setting}\n", encoding="utf-8")
    line = 4 if key == "spec" else 5
    with pytest.raises(ConfigError) as info:
        load_config(path)
    err = info.value
    assert isinstance(err, TltlcError) and err.exit_code == 2
    assert (err.key, err.path, err.line) == (key, str(path), line)
    first, hint = err.render().split("\n")
    assert first == f"{path}:{line}: error: {headline}"
    assert hint.startswith("hint: ")


def test_flags_are_checked_by_the_same_schema() -> None:
    with pytest.raises(ConfigError, match=r"seeds: expected an integer, got True"):
        load_config(None, {"spec": "a", "world": "b", "seeds": True})
    with pytest.raises(ConfigError, match=r"gamma: expected a number, got 'x'"):
        load_config(None, {"spec": "a", "world": "b", "gamma": "x"})
    cfg = load_config(None, {"spec": "a", "world": "b", "gamma": 1, "weights": None})
    assert cfg.learner.gamma == 1.0 and isinstance(cfg.learner.gamma, float)
    assert cfg.inputs.weights is None


def test_train_config_schema_comes_from_the_real_type_hints() -> None:
    fields = CONFIG_SCHEMA.fields
    # every setting some learner's runs record, and the preset (a name for some of them)
    recorded = set().union(*(TrainConfig.of(spec="s", world="w", algo=a).to_json()
                             for a in ("ppo", "gaps", "qlearning")))
    assert set(fields) == recorded | {"preset"}
    assert "gaps_baseline" not in TrainConfig.of(spec="s", world="w").to_json()
    assert CONFIG_SCHEMA.required == ("spec", "world")
    assert fields["seeds"].type == Integer() and fields["gamma"].type == Number()
    assert fields["algo"].type == String(min_length=1)
    assert fields["weights"].type == Nullable(String(min_length=1))
    assert fields["episodes"].default == 10_000


# --------------------------------------------------------------- the generic checker


@dataclass(frozen=True)
class _Example:  # annotations are strings here (from __future__ import annotations)
    n: int
    x: float = 0.0
    flag: bool = False
    label: str | None = None
    mode: Literal["a", "b"] = "a"


def test_of_hint_reads_real_hints_not_strings() -> None:
    r = record_of(_Example)
    assert [f.type for f in r.fields.values()] == [
        Integer(), Number(), Boolean(), Nullable(String(min_length=1)), Enum(("a", "b"))]
    assert r.required == ("n",) and r.defaults == {"x": 0.0, "flag": False, "label": None,
                                                   "mode": "a"}
    with pytest.raises(TypeError):
        of_hint(list[int])


@pytest.mark.parametrize(("tp", "value", "ok"), [
    (int, 3, 3), (int, True, None), (int, 3.0, None),
    (float, 3, 3.0), (float, True, None), (float, float("inf"), None),
    (bool, True, True), (bool, 1, None),
    (str, "a", "a"), (str, "", None), (str, None, None),
    (str | None, None, "none"), (str | None, 1, None),
])
def test_int_bool_float_str_optional(tp: object, value: object, ok: object) -> None:
    t = of_hint(tp)
    if ok is None:
        with pytest.raises(Mismatch):
            t.conform(value)
        return
    got = t.conform(value)
    assert got == (None if ok == "none" else ok) and type(got) is type(None if ok == "none"
                                                                      else ok)
