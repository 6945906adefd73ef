"""The energy table of an FSPA (paper, Eqs. 4-6).

``J(q)`` is the weighted shortest distance from ``q`` to a final state over FSPA edges
between distinct states (self-loops never shorten a path). ``J`` of a final state is 0. The
trap cannot reach a final state, so its ``J`` is infinite in the paper; tltlc stores it as
``None`` (``null`` in JSON) and gives rewards the finite ``trap_value = 1 + max finite J``.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ArtifactError, Location
from .fspa import Fspa


@dataclass(frozen=True)
class Weights:
    default: float = 1.0
    edges: dict[tuple[int, int], float] = field(default_factory=dict)

    def of(self, source: int, target: int) -> float:
        return self.edges.get((source, target), self.default)

    def to_json(self) -> dict:
        return {
            "default": _num(self.default),
            "edges": [
                {"source": s, "target": t, "weight": _num(w)}
                for (s, t), w in sorted(self.edges.items())
            ],
        }


@dataclass(frozen=True)
class Energy:
    J: dict[int, float | None]
    trap_value: float
    weights: Weights


def _num(x: float) -> int | float:
    return int(x) if float(x).is_integer() else float(x)


def energy(fspa: Fspa, weights: Weights | None = None) -> Energy:
    """Dijkstra from the final states over reversed edges."""
    weights = weights or Weights()
    incoming: dict[int, list[tuple[int, float]]] = {s.id: [] for s in fspa.states}
    for e in fspa.edges:
        if e.source != e.target:
            incoming[e.target].append((e.source, weights.of(e.source, e.target)))
    dist = {s.id: math.inf for s in fspa.states}
    heap = []
    for q in fspa.finals:
        dist[q] = 0.0
        heap.append((0.0, q))
    heapq.heapify(heap)
    while heap:
        d, q = heapq.heappop(heap)
        if d > dist[q]:
            continue
        for p, w in incoming[q]:
            nd = d + w
            if nd < dist[p]:
                dist[p] = nd
                heapq.heappush(heap, (nd, p))
    J: dict[int, float | None] = {q: (None if math.isinf(d) else d) for q, d in dist.items()}
    finite = [d for d in J.values() if d is not None]
    trap_value = 1.0 + (max(finite) if finite else 0.0)
    return Energy(J, trap_value, weights)


def energy_json(en: Energy, fspa_sha256: str) -> dict:
    return {
        "format": "tltlc.energy",
        "version": 1,
        "fspa_sha256": fspa_sha256,
        "weights": en.weights.to_json(),
        "J": {str(q): (None if v is None else _num(v)) for q, v in sorted(en.J.items())},
        "trap_value": _num(en.trap_value),
    }


def load_weights(path: Path, fspa: Fspa) -> Weights:
    """Read a weights YAML file: ``default: w`` and ``edges: [{source, target, weight}]``."""
    import yaml

    p = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ArtifactError(f"{p}: cannot read the weights file ({exc.strerror})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        loc = Location(p, mark.line + 1, mark.column + 1) if mark else Location(p)
        raise ArtifactError(
            "the weights file is not valid YAML",
            location=loc,
            hint="see docs/formats.md for the weights format",
        ) from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ArtifactError(
            "the weights file must be a mapping",
            location=Location(p, 1),
            hint="write `default: 1` and `edges: [...]`",
        )

    def bad(where: str, msg: str) -> ArtifactError:
        return ArtifactError(
            f"{where}: {msg}",
            location=Location(p),
            hint="weights are positive numbers on existing FSPA edges (docs/formats.md)",
        )

    for key in data:
        if key not in ("default", "edges"):
            raise bad(str(key), "unknown key (expected `default` or `edges`)")

    def positive(where: str, w: object) -> float:
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not (0 < w < math.inf):
            raise bad(where, f"weight must be a positive finite number, got {w!r}")
        return float(w)

    default = positive("default", data.get("default", 1))
    existing = {(e.source, e.target) for e in fspa.edges if e.source != e.target}
    edges: dict[tuple[int, int], float] = {}
    items = data.get("edges", []) or []
    if not isinstance(items, list):
        raise bad("edges", "must be a list of {source, target, weight}")
    for i, item in enumerate(items):
        where = f"edges[{i}]"
        if not isinstance(item, dict) or set(item) != {"source", "target", "weight"}:
            raise bad(where, "must have exactly the keys source, target, weight")
        s, t = item["source"], item["target"]
        if not all(isinstance(x, int) and not isinstance(x, bool) for x in (s, t)):
            raise bad(where, "source and target must be state ids (integers)")
        if (s, t) not in existing:
            raise bad(where, f"the FSPA has no edge {s!r} -> {t!r} between distinct states")
        edges[(s, t)] = positive(where + ".weight", item["weight"])
    return Weights(default, edges)
