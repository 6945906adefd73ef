"""The energy table of an FSPA (paper, Eqs. 4-6).

``J(q)`` is the weighted shortest distance from ``q`` to a final state over FSPA edges
between distinct states (self-loops never shorten a path). ``J`` of a final state is 0. The
trap cannot reach a final state, so its ``J`` is infinite in the paper; tltlc stores it as
``None`` (``null`` in JSON) and gives rewards the finite ``trap_value = 1 + max finite J``.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import ArtifactError
from .fspa import Fspa

if TYPE_CHECKING:
    from ..schema import Record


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


def energy(fspa: Fspa, weights: Weights | None = None,
           pairs: Iterable[tuple[int, int]] | None = None) -> Energy:
    """Dijkstra from the final states over reversed edges (all of the FSPA's, or only the
    ``(source, target)`` pairs given)."""
    weights = weights or Weights()
    incoming: dict[int, list[tuple[int, float]]] = {s.id: [] for s in fspa.states}
    if pairs is None:
        pairs = fspa.edge_pairs()
    for s, t in pairs:
        if s != t:
            incoming[t].append((s, weights.of(s, t)))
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


_WEIGHTS_HINT = "weights are positive numbers on existing FSPA edges (docs/formats.md)"


def _weights_schema() -> tuple[Record, Record]:
    """The declared schema of a weights file (docs/formats.md), and that of one edge."""
    # imported here, as in load_weights: tltlc.schema reads YAML nodes (it imports yaml)
    from ..schema import Field, Integer, ListOf, Number, Record

    weight = Number(exclusive_minimum=0)
    edge = Record({
        "source": Field(Integer(), required=True, what="a state id",
                        hint="source and target are FSPA state ids (integers)"),
        "target": Field(Integer(), required=True, what="a state id",
                        hint="source and target are FSPA state ids (integers)"),
        "weight": Field(weight, required=True, hint=_WEIGHTS_HINT),
    })
    return Record({
        "default": Field(weight, default=1, hint=_WEIGHTS_HINT),
        "edges": Field(ListOf(edge)),
    }), edge


def load_weights(path: Path, fspa: Fspa) -> Weights:
    """Read a weights YAML file: ``default: w`` and ``edges: [{source, target, weight}]``.

    The file goes through the positioned YAML layer (:mod:`tltlc.positioned`), so every
    mistake is an :class:`ArtifactError` at ``file:line`` that starts with the YAML path of
    the value (``edges[2].weight``)."""
    # imported here: `tltlc compile SPEC` without weights loads no yaml (docs/architecture.md)
    from ..positioned import Document, raising

    doc = Document.from_file(path, raising(ArtifactError), noun="weights file",
                             docs="docs/formats.md")
    schema, edge = _weights_schema()
    root = doc.root()
    if root is None:  # an empty file: every edge weighs 1
        return Weights()
    top = schema.keys(doc, root, "a weights file", "{default: 1, edges: [...]}")
    default = 1.0
    if "default" in top:
        default = schema.fields["default"].check(doc, top["default"])
    existing = {(s, t) for s, t in fspa.edge_pairs() if s != t}
    edges: dict[tuple[int, int], float] = {}
    ey = top.get("edges")
    if ey is not None and not ey.is_null:  # `edges:` with nothing after it: no edges
        doc.expect(ey, "seq", "a list of edges", "write edges: [{source: 0, target: 1, "
                   "weight: 2.5}]")
        for item in ey.value:
            entry = edge.keys(doc, item, "an edge", "{source: 0, target: 1, weight: 2.5}")
            s = edge.fields["source"].check(doc, entry["source"])
            t = edge.fields["target"].check(doc, entry["target"])
            if (s, t) not in existing:
                raise doc.fail_at(item, f"the FSPA has no edge {s!r} -> {t!r} between "
                                  "distinct states", _WEIGHTS_HINT)
            edges[(s, t)] = edge.fields["weight"].check(doc, entry["weight"])
    return Weights(default, edges)
