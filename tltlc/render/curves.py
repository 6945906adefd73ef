"""Averaged learning curves of training runs: ``tltlc render curves`` (the paper's Fig. 4).

Per run, the curve is the normalized original reward of each training episode
(``curves.npz``'s ``outcome``: +1 success, -1 trap, 0 otherwise, i.e. Eq. 1 divided by
``C``), smoothed per seed by a trailing moving average over ``window`` episodes (the first
episodes average over the episodes so far), then averaged over the seeds whose greedy
deployment rollout is optimal (``report.json``'s ``per_seed[].optimal``, written by
``tltlc evaluate``), as the paper averages the runs that converged. The shaded band is one
standard deviation across those seeds; the legend gives their number. Every seed is used
with ``all_seeds``, when the run has no (current) ``report.json``, or when no seed
converged (the legend says which). With several runs, the title names the settings in
which they differ (``config.json``; the spec and the world by file name and hash) and each
legend entry gives its values of them.

With ``diagnostics`` two more panels share the episode axis, for the same seeds and window:
the trap share (episodes ending in the trap) and the mean energy at the episode's end (Jw,
the energy over the edges the world can take, or J where the run has no Jw; the trap
counts as 1 + the largest finite value), from curves.npz's ``last_q`` and ``end_energy``
(for runs written before ``end_energy`` existed, computed from the run's task).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ArtifactError, TltlcError
from ..learn.config import config_from_json
from ..learn.diagnostics import state_info
from ..learn.records import RunMeta
from ..learn.reports import differing_settings, read_report, run_settings
from ..learn.runs import load_npz, load_run_game, read_run
from . import FIGURE_FORMATS, output_path, pyplot, save_figure

MAX_DEFAULT_WINDOW = 100
CURVES_FORMAT = "tltlc.curves"


def default_window(episodes: int) -> int:
    """``episodes // 20``, between 1 and 100 (100 for the paper's 10 000 episodes)."""
    return max(1, min(MAX_DEFAULT_WINDOW, episodes // 20))


def moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over ``window`` rows of ``x [E, S]`` (fewer for the first rows)."""
    E = x.shape[0]
    c = np.cumsum(np.concatenate([np.zeros((1,) + x.shape[1:]), x.astype(float)]), axis=0)
    hi = np.arange(1, E + 1)
    lo = np.maximum(0, hi - window)
    return (c[hi] - c[lo]) / (hi - lo).reshape((-1,) + (1,) * (x.ndim - 1))


@dataclass(frozen=True)
class RunCurve:
    run: str
    algo: str
    reward: str
    seeds: tuple[int, ...]         # all seeds of the run
    used: tuple[int, ...]          # the seeds averaged
    why: str                       # "optimal", "all-seeds", "no-report", "none-converged"
    mean: np.ndarray               # [E]
    std: np.ndarray                # [E]
    note: str | None               # a line for the user, or None
    trap: np.ndarray | None = None     # [E] trap share (with diagnostics)
    energy: np.ndarray | None = None   # [E] mean energy at the episode's end
    energy_name: str = "Jw"            # "Jw", or "J" where the run has no Jw
    settings: dict[str, str] = field(default_factory=dict)   # reports.run_settings
    optimum: float | None = None   # a stochastic world: the centralized success probability


def _load_curves(run: Path) -> tuple[np.ndarray, list[int], dict[str, np.ndarray]]:

    path = run / "curves.npz"
    data = load_npz(path, CURVES_FORMAT)
    if "outcome" not in data or "seeds" not in data:
        raise ArtifactError(f"{path}: not a {CURVES_FORMAT} file (no outcome/seeds)")
    outcome = np.asarray(data["outcome"], dtype=float)
    seeds = [int(s) for s in data["seeds"]]
    if outcome.ndim != 2 or outcome.shape[1] != len(seeds):
        raise ArtifactError(f"{path}: outcome has shape {outcome.shape}, expected "
                            f"[episodes, {len(seeds)}]")
    if outcome.shape[0] == 0:
        raise ArtifactError(f"{path}: no episodes recorded yet")
    return outcome, seeds, data


def _end_energy(run: Path, meta: RunMeta, data: dict[str, np.ndarray]
                ) -> tuple[np.ndarray, str]:
    """The energy table of the episodes' ends: curves.npz's, or the run's task's."""
    if "end_energy" in data:
        return (np.asarray(data["end_energy"], dtype=float),
                str(data.get("end_energy_name", "Jw")))
    cfg = config_from_json(meta["config"], str(run / "config.json"))
    return state_info(load_run_game(run, meta, cfg)).end_energy()


def run_curve(run_dir: str | Path, window: int | None = None, all_seeds: bool = False,
              diagnostics: bool = False) -> RunCurve:
    """The averaged curve of one run folder (see the module's docstring)."""

    run = Path(run_dir)
    meta = read_run(run)
    cfg = meta.get("config", {})
    outcome, seeds, data = _load_curves(run)
    E, S = outcome.shape
    w = default_window(E) if window is None else window
    note = None
    used = list(range(S))
    why = "all-seeds"
    optimum = None
    if not all_seeds:
        rp = run / "report.json"
        if not rp.exists():
            why = "no-report"
            note = (f"{run}: no report.json, so all {S} seeds are averaged "
                    f"(`tltlc evaluate {run}` finds the optimal ones)")
        else:
            report = read_report(rp, meta)   # this run's (its run id), every key there
            optimum = (report.get("stochastic_world") or {}).get("optimal_probability")
            flags = {int(r["seed"]): bool(r.get("optimal")) for r in report.get("per_seed", [])
                     if isinstance(r, dict) and "seed" in r}
            if sorted(flags) != sorted(seeds) or report.get("episodes_trained") != E:
                why = "no-report"
                note = (f"{run}: report.json is not about these {S} seeds and {E} episodes; "
                        f"all seeds are averaged (rerun `tltlc evaluate {run}`)")
            else:
                used = [j for j, s in enumerate(seeds) if flags[s]]
                why = "optimal"
                if not used:
                    used = list(range(S))
                    why = "none-converged"
    smooth = moving_average(outcome[:, used], w)
    trap = energy = None
    name = "Jw"
    if diagnostics:
        trap = moving_average(outcome[:, used] == -1, w).mean(axis=1)
        last_q = data.get("last_q")
        if last_q is None or last_q.shape != outcome.shape:
            raise ArtifactError(f"{run / 'curves.npz'}: no last_q of shape {outcome.shape}")
        try:
            table, name = _end_energy(run, meta, data)
        except TltlcError as err:
            raise ArtifactError(f"{run}: no energy table for the episodes' ends ({err})",
                                hint=err.hint) from None
        if int(last_q.max()) >= len(table):
            raise ArtifactError(f"{run / 'curves.npz'}: last_q beyond the energy table")
        energy = moving_average(table[last_q[:, used]], w).mean(axis=1)
    return RunCurve(str(run), str(cfg.get("algo", "?")), str(cfg.get("reward", "?")),
                    tuple(seeds), tuple(seeds[j] for j in used), why, smooth.mean(axis=1),
                    smooth.std(axis=1), note, trap, energy, name, run_settings(meta),
                    None if optimum is None else float(optimum))


def _legend(c: RunCurve, label: str) -> str:
    k, S = len(c.used), len(c.seeds)
    if c.why == "optimal":
        return f"{label} ({k} of {S} seeds optimal)"
    if c.why == "none-converged":
        return f"{label} (no seed converged: all {S} seeds)"
    if c.why == "no-report":
        return f"{label} (all {S} seeds, not evaluated)"
    return f"{label} (all {S} seeds)"


def draw_curves(curves: Sequence[RunCurve], window: int | Sequence[int],
                diagnostics: bool = False) -> object:
    plt = pyplot()
    if diagnostics:
        fig, axes = plt.subplots(3, 1, figsize=(7.2, 8.4), sharex=True,
                                 gridspec_kw={"height_ratios": [2, 1, 1]})
        ax = axes[0]
    else:
        fig, ax = plt.subplots(figsize=(7.2, 4.2))
    differ = differing_settings([c.settings for c in curves]) if len(curves) > 1 else []
    base = [", ".join([c.algo, c.reward] + [f"{k}={c.settings.get(k, '-')}" for k in differ
                                             if k not in ("algo", "reward")])
            for c in curves]
    labels = [f"{lab} [{Path(c.run).name}]" if base.count(lab) > 1 else lab
              for lab, c in zip(base, curves, strict=True)]
    windows = [window] * len(curves) if isinstance(window, int) else list(window)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, c in enumerate(curves):
        col = colours[k % len(colours)]
        x = np.arange(1, len(c.mean) + 1)
        lo, hi = np.clip(c.mean - c.std, -1, 1), np.clip(c.mean + c.std, -1, 1)
        ax.fill_between(x, lo, hi, color=col, alpha=0.2, linewidth=0, gid=f"band-{k}")
        ax.plot(x, c.mean, color=col, linewidth=1.6, label=_legend(c, labels[k]),
                gid=f"curve-{k}")
        if c.optimum is not None:   # a stochastic world: what no policy beats on average
            ax.axhline(c.optimum, color=col, linestyle="--", linewidth=1.0,
                       label=f"centralized optimum: success probability {c.optimum:.4f}",
                       gid=f"optimum-{k}")
    if diagnostics:
        _draw_diagnostics(axes[1], axes[2], curves, colours)
    else:
        ax.set_xlabel("episode")
    ax.set_ylabel("normalized original reward")
    ax.set_ylim(-1.05, 1.05)
    ax.set_xlim(1, max(2, max(len(c.mean) for c in curves)))
    ax.axhline(0, color="#999999", linewidth=0.6, zorder=0)
    ax.grid(True, linewidth=0.4, alpha=0.5)
    ws = sorted(set(windows))
    wtext = ", ".join(str(w) for w in ws)
    title = (f"Learning curves: mean ± 1 s.d. over seeds, moving average of {wtext} "
             f"episode{'s' if ws != [1] else ''}")
    if len(curves) > 1:
        title += "\nsettings that differ: " + (", ".join(differ) if differ else "none")
    ax.set_title(title, fontsize=10, loc="left", gid="title")
    ax.legend(loc="lower right", fontsize=8, framealpha=0.9)
    return fig


def _draw_diagnostics(trap_ax, energy_ax, curves: Sequence[RunCurve], colours: list) -> None:
    """The trap share and the mean energy at the episodes' ends, one line per run."""
    for k, c in enumerate(curves):
        col = colours[k % len(colours)]
        x = np.arange(1, len(c.mean) + 1)
        if c.trap is not None:
            trap_ax.plot(x, c.trap, color=col, linewidth=1.4, gid=f"trap-{k}")
        if c.energy is not None:
            energy_ax.plot(x, c.energy, color=col, linewidth=1.4, gid=f"energy-{k}")
    names = sorted({c.energy_name for c in curves})
    trap_ax.set_ylabel("trap share")
    trap_ax.set_ylim(-0.03, 1.03)
    energy_ax.set_ylabel(f"mean {' or '.join(names)} at the end")
    energy_ax.set_xlabel("episode")
    top = max([float(c.energy.max()) for c in curves if c.energy is not None] or [1.0])
    energy_ax.set_ylim(0, 1.05 * max(top, 1e-9))
    for a in (trap_ax, energy_ax):
        a.grid(True, linewidth=0.4, alpha=0.5)


def render_curves(runs: Sequence[str | Path], out: str | Path | None = None, *,
                  all_seeds: bool = False, window: int | None = None,
                  diagnostics: bool = False) -> tuple[Path, list[str]]:
    """Draw the runs' averaged learning curves into ``out``; returns it and the notes.
    With ``diagnostics``, the trap share and the mean Jw at the episodes' end below.

    Default output: ``RUN/curves.png`` for one run, ``build/curves.png`` for several."""
    if not runs:
        raise ArtifactError("no run folder given", hint="pass one or more run folders")
    if window is not None and window < 1:
        raise ArtifactError(f"the moving-average window must be >= 1, got {window}")
    if out is None:
        out = Path(runs[0]) / "curves.png" if len(runs) == 1 else Path("build") / "curves.png"
    target = output_path(out, FIGURE_FORMATS)
    curves = [run_curve(r, window, all_seeds, diagnostics) for r in runs]
    windows = [default_window(len(c.mean)) if window is None else window for c in curves]
    save_figure(draw_curves(curves, windows, diagnostics), target)
    return target, [c.note for c in curves if c.note]
