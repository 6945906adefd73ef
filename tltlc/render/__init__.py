"""Pictures of tltlc's artifacts: automata, worlds with trajectories, learning curves.

- :mod:`tltlc.render.fspa`: an FSPA drawn by Graphviz's ``dot`` (the paper's Fig. 3);
- :mod:`tltlc.render.world`: a world, and a run's greedy deployment trajectory (Figs. 2, 5);
- :mod:`tltlc.render.curves`: averaged learning curves of runs (Fig. 4).

matplotlib is imported lazily, with the non-interactive Agg backend, only when a picture is
drawn (``import tltlc`` never imports it). Every picture is written atomically and is
deterministic: the same inputs give the same bytes (fixed SVG hash salt, no dates or
software versions in the metadata).
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

from ..artifacts import write_atomic
from ..errors import TltlcError

SVG_HASH_SALT = "tltlc"
FIGURE_FORMATS = (".png", ".svg", ".pdf")


class RenderError(TltlcError):
    """A picture that cannot be drawn: unknown output format, missing tool output."""


def output_path(out: str | Path, allowed: tuple[str, ...]) -> Path:
    """``out`` as a path, its suffix checked against ``allowed`` (``.png``, ...)."""
    p = Path(out)
    if p.suffix.lower() not in allowed:
        shown = p.suffix or "no extension"
        raise RenderError(f"{p}: cannot write {shown!s} pictures",
                          hint="end the output name with " + ", ".join(allowed))
    return p


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend, with tltlc's deterministic settings."""
    try:
        import matplotlib
    except ImportError:  # pragma: no cover - a declared dependency
        raise RenderError("matplotlib is not installed",
                          hint="pip install matplotlib") from None
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    matplotlib.rcParams["svg.hashsalt"] = SVG_HASH_SALT
    matplotlib.rcParams["path.simplify"] = True
    return plt


def _metadata(fmt: str) -> dict[str, Any]:
    if fmt == "svg":
        return {"Date": None, "Creator": "tltlc"}
    if fmt == "pdf":
        return {"CreationDate": None, "ModDate": None, "Creator": "tltlc", "Producer": "tltlc"}
    return {"Software": None}


def save_figure(fig: Any, out: Path, dpi: int = 150) -> None:
    """Write ``fig`` to ``out`` (format from the suffix) atomically, then close it."""
    plt = pyplot()
    fmt = out.suffix.lower().lstrip(".")
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format=fmt, dpi=dpi, metadata=_metadata(fmt), bbox_inches="tight",
                    pad_inches=0.1)
    finally:
        plt.close(fig)
    write_atomic(out, buf.getvalue())
