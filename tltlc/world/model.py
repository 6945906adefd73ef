"""The typed, frozen world model that every later stage reads.

Vertices are numbered 0..|V|-1 internally (``Graph.labels`` holds the names users write;
on a grid the label of vertex ``row * cols + col`` is that number). Agents and requests
keep the order of the world file.
"""

from __future__ import annotations

from dataclasses import dataclass

GRID_DIRECTIONS = ("N", "E", "S", "W")


@dataclass(frozen=True)
class Graph:
    labels: tuple[str, ...]                       # vertex index -> name as written by users
    present: tuple[bool, ...]                     # False for blocked grid cells
    neighbors: tuple[tuple[int | None, ...], ...]  # vertex -> k-th neighbour (None: none)
    grid: tuple[int, int] | None = None           # (rows, cols) for grid worlds

    @property
    def num_vertices(self) -> int:
        return len(self.labels)

    @property
    def max_degree(self) -> int:
        return max((len(n) for n in self.neighbors), default=0)

    def index(self, label: str | int) -> int | None:
        """Vertex index of a label (``12`` or ``"12"`` on grids, a name on general graphs)."""
        key = str(label)
        for i, name in enumerate(self.labels):
            if name == key and self.present[i]:
                return i
        return None


@dataclass(frozen=True)
class Request:
    name: str
    at: tuple[int, ...]        # l(s): vertex indices
    owners: tuple[int, ...]    # I_s: agent indices, in agent order
    serve: str = "all"         # "all": every owner together; "any": any one owner alone

    @property
    def shared(self) -> bool:
        """Served by all of its owners together (``serve: all`` with several owners)."""
        return len(self.owners) > 1 and self.serve == "all"

    @property
    def any_of(self) -> bool:
        """Served by any one of its several owners alone (``serve: any``)."""
        return len(self.owners) > 1 and self.serve == "any"


@dataclass(frozen=True)
class Agent:
    name: str
    start: int                      # vertex index
    services: tuple[int, ...]       # Σ_i: request indices, in the order of the world file
    reach: tuple[int, ...]          # V_i: vertex indices the agent may occupy
    slip: float = 0.0               # P(a move fails: the agent stays)
    fail: float = 0.0               # P(a service action does nothing)


@dataclass(frozen=True)
class World:
    name: str
    graph: Graph
    requests: tuple[Request, ...]
    agents: tuple[Agent, ...]
    horizon: int
    actions: str                    # "neighbors" or "vertices"
    go: float = 0.5                 # C1 = C3 of Eqs. 7-8
    do: float = 1.0                 # C2
    path: str = "<world>"
    zones: tuple[tuple[str, tuple[int, ...]], ...] = ()   # (name, vertex indices), file order

    @property
    def stochastic(self) -> bool:
        """Whether some agent slips or fails (docs/world.md, "Dynamics"): then the game's
        transitions are random and the planner's answer is a probability."""
        return any(a.slip > 0 or a.fail > 0 for a in self.agents)

    def zone(self, name: str) -> tuple[int, ...] | None:
        """The vertices of the zone ``name`` (None: no such zone)."""
        return next((vs for z, vs in self.zones if z == name), None)

    def agent_index(self, name: str) -> int | None:
        return next((i for i, a in enumerate(self.agents) if a.name == name), None)

    def request_index(self, name: str) -> int | None:
        return next((i for i, r in enumerate(self.requests) if r.name == name), None)
