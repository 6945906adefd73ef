"""A training's set-up, computed once per task and cached (docs/learning.md, "Set-up cache").

Before its first episode a training needs, beyond the compiled task, the results of two
world searches, which are deterministic in the task alone:

- the *world edges*: the FSPA edges some run of the world takes within the horizon
  (:func:`~tltlc.product.reach.world_edges`), from which the world energy ``Jw`` follows
  (:meth:`tltlc.task.Task.world_energy`: the ``Jw`` and ``phi`` rewards, ``metrics.csv``'s
  end energy), or the :class:`~tltlc.errors.PlanError` of a world too large to search;
- the exact *time-to-go table* of the ``togo`` reward (:mod:`tltlc.product.togo`), when the
  reward has that term.

:func:`prepare` computes them, or reads them from the cache file ``FOLDER/<address>.npz``:
``RUN/setup/`` for ``tltlc train`` (read again by ``--resume`` and by the run's worker
processes), ``OUT/setup/`` for a sweep (shared by every run of a task, whatever its
configuration). The *address* is the sha256 of the canonical JSON of what the arrays
depend on (:func:`address_inputs`): the automaton (its sha256, which covers the spec's
atoms), the world file's bytes, the search bounds, the cache format and the tltlc version;
the weights are not in it (J is recomputed from the edges and the weights, a Dijkstra over
the automaton). The file is an npz of plain arrays and a JSON ``header`` (no pickle, read
with ``allow_pickle=False``), written atomically (a temporary file and a rename: two runs
writing the same address at once each write a whole file, and a reader never sees half of
one). A file that does not load (truncated, not a zip, a bad CRC-32, other keys, shapes or
dtypes, a header for other inputs) is ignored: the set-up is computed again and the file
rewritten.

A sweep caches every set-up in its ``setup/`` folder, shared by its runs. A run of its own
caches only a set-up worth it: one whose world may hold at least
:data:`CACHE_MIN_WORK` position tuples x joint outcomes (:func:`work`), the same bound the
memory preflight uses. Below it the searches take about a second and the run folder gets
no ``setup/``. The joint tables of the environment (:meth:`tltlc.game.env.VecEnv`, at most
``MAX_JOINT_ENTRIES`` entries, well under a second) are not cached.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from .. import __version__
from ..artifacts import json_bytes, sha256_bytes, write_atomic
from ..automata.product import ProductFspa
from ..errors import PlanError, TltlcError
from ..limits import Refused, check_regular, count_text
from ..product.dynamics import num_actions
from ..product.limits import DEFAULT_MAX_STATES
from ..product.reach import world_edges
from ..product.togo import MAX_TOGO_ENTRIES, TimeToGo, time_to_go, togo_kind
from ..task import decomposed_world_error
from ..world.model import World
from .config import TrainConfig
from .runs import Game

FORMAT = "tltlc.setup"
VERSION = 1
SETUP_DIR = "setup"        # RUN/setup/ and OUT/setup/
SETUP_KEY = "setup_file"   # in the settings a worker process gets: the cache file to read
NAME_DIGITS = 16           # hex digits of the address in the file name (the header has all)
# position tuples x joint outcomes (:func:`work`) from which a set-up is cached: about a
# second of world searches on a 2-core machine (docs/performance.md, "Run set-up")
CACHE_MIN_WORK = 1_000_000

# what each piece is called in the progress line
NAMES = {"edges": "world energy", "togo": "time-to-go table"}
# the arrays of each piece in the file
MEMBERS = {"edges": ("edges",),
           "togo": ("togo_table", "togo_rindex", "togo_mult", "togo_codes")}
NPY_SLACK = 4096           # bytes a member may hold beyond its array (the .npy header)


def needs(cfg: TrainConfig, game: Game) -> tuple[str, ...]:
    """The pieces a training of ``cfg`` uses: the world edges always (its end energy), the
    exact time-to-go table with the ``togo`` reward where it uses the exact one (its
    bound, :mod:`tltlc.product.bound`, costs less than reading a file: never cached)."""
    if "togo" in cfg.reward.terms.split("+") and \
            togo_kind(game.world, game.fspa, cfg.reward.togo) == "exact":
        return ("edges", "togo")
    return ("edges",)


def work(world: World) -> int:
    """Position tuples x joint actions of ``world`` (every agent's reach and start, and its
    actions): a bound of the world graph's edges, which the searches' time follows."""
    tuples = math.prod(len(set(a.reach) | {a.start}) for a in world.agents)
    return tuples * math.prod(num_actions(world, i) for i in range(len(world.agents)))


def address_inputs(game: Game) -> dict[str, Any]:
    """What the cached arrays depend on (the address is the sha256 of its canonical JSON)."""
    return {"format": FORMAT, "version": VERSION, "tltlc_version": __version__,
            "fspa_sha256": game.sha256["fspa"], "world_sha256": game.sha256["world"],
            "world_max_states": DEFAULT_MAX_STATES, "togo_max_entries": MAX_TOGO_ENTRIES}


def address_of(inputs: dict[str, Any]) -> str:
    return sha256_bytes(json_bytes(inputs))


def cache_path(folder: Path, address: str) -> Path:
    return Path(folder) / f"{address[:NAME_DIGITS]}.npz"


@dataclass
class Setup:
    """A training's set-up: ``edges`` (a frozenset of FSPA edges, or the PlanError of the
    world search), ``togo`` (None without the ``togo`` reward), where it came from
    (``source``: ``computed`` and cached, ``cache``, ``cache+computed`` (part of it read, the
    rest computed, the file rewritten) or ``uncached`` (below :data:`CACHE_MIN_WORK`)),
    the seconds :func:`prepare` took, and the cache file (None if not cached)."""

    address: str
    edges: frozenset[tuple[int, int]] | PlanError | None
    togo: TimeToGo | None
    source: str
    seconds: float
    path: Path | None

    def apply(self, game: Game) -> Game:
        """``game`` with this set-up: its task's world energy from the edges (no search),
        and the time-to-go table its environment takes."""
        if self.edges is not None:
            try:
                game.task.world_energy(edges=self.edges)
            except PlanError:
                pass   # (the refusal is kept in the task: whoever asks for Jw gets it)
        return dataclasses.replace(game, togo=self.togo) if self.togo is not None else game


# ------------------------------------------------------------------------ the set-up


def prepare(game: Game, cfg: TrainConfig, folder: Path | None, *, progress: bool = False,
            pool: bool = False, stream: IO[str] | None = None,
            compute: Callable[[Game, str], Any] | None = None, always: bool = False) -> Setup:
    """The set-up of a training of ``cfg`` on ``game``: read from ``folder``'s cache file
    where it holds the pieces needed, the rest computed (``compute(game, piece)``, default
    :func:`compute_piece`) and, for a world of at least :data:`CACHE_MIN_WORK`, the file
    (re)written with every piece known. ``pool``: the environments are worker processes'
    (:class:`~tltlc.learn.shards.PoolShards`); they read the file, so a set-up too small to
    be cached computes only the world edges here (the time-to-go table is then the
    workers' own, as without a cache). ``progress``: one line on ``stream`` (stderr) when
    the set-up is cached (a long one): what is computed, at its start, completed with the
    seconds it took; or where it was read from. ``always``: cache whatever its size (a
    sweep's folder, shared by its runs). A Ctrl-C while it computes ends that line
    (``interrupted``) and goes on as KeyboardInterrupt; nothing is written then."""
    t0 = time.perf_counter()
    compute = compute if compute is not None else compute_piece
    out = stream if stream is not None else sys.stderr
    inputs = address_inputs(game)
    address = address_of(inputs)
    big = always or work(game.world) >= CACHE_MIN_WORK
    path = cache_path(folder, address) if folder is not None and big else None
    known = load(path, game, inputs) if path is not None else {}
    want = needs(cfg, game) if path is not None or not pool else ("edges",)
    missing = [p for p in want if p not in known]
    shown = progress and path is not None
    line_open = False
    if missing and shown:
        out.write(f"set-up: {_names(missing)} over up to {_tuples(game.world)} position "
                  f"tuples x {game.fspa.num_states} FSPA states ...")
        out.flush()
        line_open = True
    try:
        got = dict(known)
        for piece in missing:
            got[piece] = compute(game, piece)
        if missing and path is not None:
            save(path, game, inputs, got)
    except BaseException:
        if line_open:
            out.write(" interrupted\n" if sys.exc_info()[0] is KeyboardInterrupt else "\n")
            out.flush()
        raise
    seconds = time.perf_counter() - t0
    loaded = [p for p in want if p in known]
    if shown:
        where = str(path)
        parts = [f" {seconds:.1f} s"] if missing else []
        if loaded:
            parts.append(("; " if missing else "set-up: ") + f"{_names(loaded)} from cache "
                         f"{where}")
        if missing:
            parts.append(f"; cached in {where}")
        out.write("".join(parts) + "\n")
        out.flush()
    source = ("uncached" if path is None else "cache" if not missing else
              "cache+computed" if loaded else "computed")
    return Setup(address, got.get("edges"), got.get("togo"), source, seconds, path)


def compute_piece(game: Game, piece: str) -> Any:
    """One piece of the set-up, computed as the training would without the cache."""
    if piece == "edges":
        if isinstance(game.fspa, ProductFspa):   # Jw's search needs the monolithic automaton
            return decomposed_world_error(game.fspa)
        try:
            return frozenset(world_edges(game.world, game.fspa, DEFAULT_MAX_STATES,
                                         predicates=game.predicates))
        except PlanError as exc:   # a world too large to search: no Jw (kept, and cached)
            return exc
    if piece == "togo":
        assert not isinstance(game.fspa, ProductFspa)   # (needs() asks for exact tables only)
        return time_to_go(game.world, game.fspa, predicates=game.predicates)
    raise ValueError(f"no set-up piece {piece!r}")  # pragma: no cover - a caller's bug


def apply_file(game: Game, path: str | None) -> Game:
    """``game`` with the set-up of the cache file ``path`` where it holds a valid one for
    this task (a worker process: the driver wrote or read the file); else ``game`` as it
    is (the environment then computes what it needs, as without a cache)."""
    if not path:
        return game
    inputs = address_inputs(game)
    got = load(Path(path), game, inputs)
    if not got:
        return game
    return Setup(address_of(inputs), got.get("edges"), got.get("togo"), "cache", 0.0,
                 Path(path)).apply(game)


def _names(pieces: list[str]) -> str:
    return " and ".join(NAMES[p] for p in pieces)


def _tuples(world: World) -> str:
    """The position tuples of ``world`` (every agent's reach and start), ``39 304``."""
    n = math.prod(len(set(a.reach) | {a.start}) for a in world.agents)
    return f"{n:,}".replace(",", " ") if n <= 10**15 else count_text(n)


# ------------------------------------------------------------------------ the file


def save(path: Path, game: Game, inputs: dict[str, Any], pieces: dict[str, Any]) -> None:
    """Write ``pieces`` (``edges``, ``togo``) as the cache file ``path`` (atomically)."""
    arrays: dict[str, np.ndarray] = {}
    described: dict[str, Any] = {}
    edges = pieces.get("edges")
    if isinstance(edges, PlanError):
        described["edges"] = {"refused": {"message": edges.message, "hint": edges.hint}}
        arrays["edges"] = np.zeros((0, 2), dtype=np.int64)
    elif edges is not None:
        rows = sorted(edges)
        arrays["edges"] = np.array(rows, dtype=np.int64).reshape(len(rows), 2)
        described["edges"] = {"count": len(rows)}
    togo = pieces.get("togo")
    if togo is not None:
        a = togo.arrays()
        arrays.update({"togo_table": np.ascontiguousarray(a["table"], dtype=np.float64),
                       "togo_rindex": np.ascontiguousarray(a["rindex"], dtype=np.int64),
                       "togo_mult": np.ascontiguousarray(a["mult"], dtype=np.int64),
                       "togo_codes": np.ascontiguousarray(a["codes"], dtype=np.int64)})
        described["togo"] = {"rows": int(a["table"].shape[0])}
    header = {"format": FORMAT, "version": VERSION, "address": address_of(inputs),
              "inputs": inputs, "pieces": described}
    arrays["header"] = np.array(json.dumps(header, sort_keys=True))
    write_atomic(path, lambda fh: np.savez(fh, **arrays))  # type: ignore[arg-type]


def load(path: Path | None, game: Game, inputs: dict[str, Any]) -> dict[str, Any]:
    """The pieces of the cache file ``path`` for the task ``game`` of ``inputs``: empty
    where there is no file, or one that does not load or is for other inputs (never an
    error: the set-up is computed again)."""
    if path is None:
        return {}
    try:
        check_regular(path)
    except (OSError, Refused):
        return {}
    try:
        return _read(path, game, inputs)
    except (_Damaged, OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile,
            zlib.error, TltlcError):
        return {}


class _Damaged(Exception):
    """A cache file that is not what its header says."""


def _expect(cond: bool) -> None:
    if not cond:
        raise _Damaged


def _read(path: Path, game: Game, inputs: dict[str, Any]) -> dict[str, Any]:
    world, Q = game.world, game.fspa.num_states
    n, V = len(world.agents), world.graph.num_vertices
    with np.load(path, allow_pickle=False) as z:
        names = set(z.files)
        _expect("header" in names)
        _expect(_size(z, "header") <= 1 << 16)
        header = json.loads(str(z["header"][()]))
        _expect(isinstance(header, dict) and header.get("format") == FORMAT
                and header.get("version") == VERSION and header.get("inputs") == inputs
                and header.get("address") == address_of(inputs))
        described = header.get("pieces")
        _expect(isinstance(described, dict) and set(described) <= set(MEMBERS))
        _expect(names == {"header"} | {m for p in described for m in MEMBERS[p]})
        out: dict[str, Any] = {}
        if "edges" in described:
            d = described["edges"]
            _expect(isinstance(d, dict))
            if "refused" in d:
                r = d["refused"]
                _expect(isinstance(r, dict) and isinstance(r.get("message"), str)
                        and (r.get("hint") is None or isinstance(r.get("hint"), str)))
                out["edges"] = PlanError(r["message"], hint=r.get("hint"))
            else:
                count = d.get("count")
                _expect(isinstance(count, int) and 0 <= count <= Q * Q)
                e = _array(z, "edges", np.int64, (count, 2))
                _expect(bool(((e >= 0) & (e < Q)).all()))
                out["edges"] = frozenset((int(a), int(b)) for a, b in e.tolist())
        if "togo" in described:
            d = described["togo"]
            got = d.get("rows") if isinstance(d, dict) else None
            if not isinstance(got, int) or not 0 < got <= MAX_TOGO_ENTRIES:
                raise _Damaged
            rows = got
            table = _array(z, "togo_table", np.float64, (rows, Q))
            rindex = _array(z, "togo_rindex", np.int64, (n, V))
            mult = _array(z, "togo_mult", np.int64, (n,))
            codes = _array(z, "togo_codes", np.int64, (rows,))
            _expect(not bool(np.isnan(table).any()) and bool((table >= 0).all()))
            _expect(bool((rindex >= -1).all()) and bool((mult >= 1).all()))
            tuples = math.prod(int((rindex[i] >= 0).sum()) for i in range(n))
            _expect(bool((codes >= 0).all()) and int(codes.max()) < tuples
                    and len(np.unique(codes)) == rows)
            out["togo"] = TimeToGo.from_arrays({"table": table, "rindex": rindex,
                                                "mult": mult, "codes": codes})
        return out


def _size(z: Any, name: str) -> int:
    return int(z.zip.getinfo(f"{name}.npy").file_size)


def _array(z: Any, name: str, dtype: type, shape: tuple[int, ...]) -> np.ndarray:
    """Member ``name``, refused unless it is ``dtype`` of ``shape`` (its size checked in
    the zip's directory before it is read)."""
    _expect(_size(z, name) <= int(np.prod(shape)) * np.dtype(dtype).itemsize + NPY_SLACK)
    a = z[name]
    _expect(a.dtype == np.dtype(dtype) and a.shape == shape)
    return a
