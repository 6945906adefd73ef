"""fspa.json and fspa.dot: the compiler's artifacts (docs/formats.md)."""

from __future__ import annotations

from .. import __version__
from .fspa import Edge, Fspa, State


def fspa_json(fspa: Fspa, source_path: str, source_sha256: str) -> dict:
    return {
        "format": "tltlc.fspa",
        "version": 1,
        "formula": fspa.formula,
        "predicates": list(fspa.predicates),
        "initial": fspa.initial,
        "states": [
            {"id": s.id, "final": s.final, "trap": s.trap, "absorbing": s.absorbing}
            for s in fspa.states
        ],
        "edges": [
            {
                "source": e.source,
                "target": e.target,
                "guard": e.guard,
                "dnf": [{a: v for a, v in cube} for cube in e.dnf],
            }
            for e in fspa.edges
        ],
        "source": {"path": source_path, "sha256": source_sha256},
        "tltlc_version": __version__,
    }


def fspa_from_json(obj: dict) -> Fspa:
    """Rebuild an :class:`Fspa` from a checked ``tltlc.fspa`` object."""
    return Fspa(
        formula=obj["formula"],
        predicates=tuple(obj["predicates"]),
        initial=obj["initial"],
        states=tuple(State(s["id"], s["final"], s["trap"], s["absorbing"]) for s in obj["states"]),
        edges=tuple(
            Edge(e["source"], e["target"], e["guard"], tuple(tuple(c.items()) for c in e["dnf"]))
            for e in obj["edges"]
        ),
    )
