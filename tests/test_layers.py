"""The package's layers import only downward (docs/architecture.md).

Every ``import`` in every module of ``tltlc/`` (at the top, inside functions, under
``TYPE_CHECKING``) is resolved to the module it names, and the importing module's layer must
be at or above the imported one's. Layers, lowest first::

    base      errors, artifacts, filenames, positioned (YAML), schema, limits, resources,
              allocator, the root's __version__
    logic     the TLTL language: syntax, parser, printer, robustness
    automata  the FSPA: construction, minimization, energy, serialization
    world     world files and the predicates bound to them
    product   team dynamics and the searches over positions x finished set x FSPA state
    task      the one task loader (task) and the compile stage (compile)
    game      the FSPA-POSG: rewards, the vectorized env, the PettingZoo adapter
    analysis  reports over a task: the plan as text, tltlc check
    learn     learners, training, evaluation, run folders
    sweep     sweeps: tasks x configurations of runs, their executors and summary
    render    pictures
    cli       the command line (cli, __main__, docs_cli) and the public API facade

A module may import from its own layer (the modules of one layer are one unit); a lower layer
never imports a higher one, so the graph cannot hide an upward edge or a cycle across layers.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "tltlc"

LAYERS: list[tuple[str, tuple[str, ...]]] = [
    ("base", ("tltlc.errors", "tltlc.artifacts", "tltlc.filenames", "tltlc.positioned",
              "tltlc.schema", "tltlc.knobs", "tltlc.limits", "tltlc.resources",
              "tltlc.allocator",
              "tltlc.__version__")),
    ("logic", ("tltlc.logic",)),
    ("automata", ("tltlc.automata",)),
    ("world", ("tltlc.world",)),
    ("product", ("tltlc.product",)),
    ("task", ("tltlc.task", "tltlc.compile")),
    ("game", ("tltlc.game",)),
    ("analysis", ("tltlc.analysis",)),
    ("learn", ("tltlc.learn",)),
    ("sweep", ("tltlc.sweep",)),
    ("render", ("tltlc.render",)),
    ("cli", ("tltlc.cli", "tltlc.__main__", "tltlc.docs_cli", "tltlc")),
]


def layer_of(module: str) -> int:
    """The index of the layer whose most specific prefix names ``module``."""
    best, best_len = None, -1
    for i, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and len(p) > best_len:
                best, best_len = i, len(p)
    if best is None:
        raise KeyError(f"{module} is in no layer: add it to LAYERS (and docs/architecture.md)")
    return best


def module_name(path: Path, root: Path = ROOT) -> str:
    rel = path.relative_to(root).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_module(name: str, root: Path) -> bool:
    rel = Path(*name.split("."))
    return (root / rel).with_suffix(".py").exists() or (root / rel / "__init__.py").exists()


def imports_of(path: Path, root: Path = ROOT) -> list[tuple[int, str]]:
    """(line, imported tltlc module) for every import in ``path``."""
    me = module_name(path, root)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.split(".")[0] == "tltlc"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] != "tltlc":
                continue
            for a in node.names:
                sub = f"{mod}.{a.name}"
                out.append((node.lineno, sub if _is_module(sub, root) or mod == "tltlc" else mod))
    return out


def violations(root: Path = ROOT) -> list[str]:
    bad = []
    for path in sorted((root / "tltlc").rglob("*.py")):
        me = module_name(path, root)
        mine = layer_of(me)
        for line, target in imports_of(path, root):
            theirs = layer_of(target)
            if theirs > mine:
                bad.append(f"{path.relative_to(root)}:{line}: {me} ({LAYERS[mine][0]}) imports "
                           f"{target} ({LAYERS[theirs][0]})")
    return bad


def test_every_module_has_a_layer() -> None:
    for path in PKG.rglob("*.py"):
        layer_of(module_name(path))


def test_imports_only_go_down() -> None:
    assert violations() == []


def test_an_upward_import_is_caught(tmp_path: Path) -> None:
    """The check can fail: a copy of the package with one upward import added."""
    import shutil

    copy = tmp_path / "tltlc"
    shutil.copytree(PKG, copy, ignore=shutil.ignore_patterns("__pycache__"))
    target = copy / "automata" / "energy.py"
    target.write_text(target.read_text(encoding="utf-8")
                      + "\n\ndef _up():\n    from ..learn.train import load_game\n",
                      encoding="utf-8")
    found = violations(tmp_path)
    assert len(found) == 1 and "tltlc.automata.energy (automata) imports tltlc.learn.train" \
        in found[0], found
