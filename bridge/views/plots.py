"""PNG plots of a finished (or interrupted) run, drawn only from the files in its run folder.

matplotlib is imported lazily, with the non-interactive Agg backend, so importing this module
(or the CLI) costs nothing and needs no display.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from bridge.outputs.atomic import replacing
from bridge.outputs.run_folder import RESOLVED_NAME, SUMMARY_NAME, read_metrics, read_paths
from bridge.views.palette import UNCERTAINTY_CMAP, uncertainty_range, vehicle_colours
from planner.certainty import CERTAINTY_LEVELS

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def _new_figure(width: float, height: float) -> Figure:
    """Make a figure on the Agg backend (no display, no global pyplot state)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), dpi=120, layout="constrained")


def plot_certainty(run_dir: str | Path, out: str | Path | None = None) -> Path:
    """Plot certainty ``1 - Z(t)/Z(0)`` vs step with the 50/75/90/98 % levels; return the PNG."""
    run_dir = Path(run_dir)
    out = Path(out) if out is not None else run_dir / "certainty.png"
    metrics = read_metrics(run_dir)
    summary = _read_json(run_dir / SUMMARY_NAME) if (run_dir / SUMMARY_NAME).exists() else {}
    name = _read_json(run_dir / RESOLVED_NAME).get("name", run_dir.name)
    fig = _new_figure(6.4, 4.0)
    ax = fig.add_subplot()
    ax.plot(metrics["step"], 100.0 * metrics["certainty"], color="C0", lw=1.6, label="certainty")
    if "pos" in metrics:
        ax.plot(metrics["step"], 100.0 * metrics["pos"], color="C2", lw=1.6,
                label="probability of success (POS)")
    reached = summary.get("steps_to_certainty", {})
    for level in CERTAINTY_LEVELS:
        ax.axhline(level, color="0.75", lw=0.8, ls="--", zorder=0)
        step = reached.get(str(level))
        if step is not None:
            ax.plot([step], [level], "o", color="C3", ms=4)
            ax.annotate(
                f"{level}% at {step}",
                (step, level),
                textcoords="offset points",
                xytext=(5, -11),
                fontsize=7,
                color="C3",
            )
    ax.set_xlabel("step")
    ax.set_ylabel("certainty 1 - Z(t)/Z(0) [%]")
    ax.set_ylim(0, 101)
    ax.set_xlim(0, max(1, int(metrics["step"].max(initial=1))))
    status = summary.get("status", "")
    ax.set_title(f"{name}" + (f" ({status})" if status and status != "complete" else ""))
    ax.grid(alpha=0.3)
    if "pos" in metrics:
        ax.set_ylabel("certainty, POS [%]")
        ax.legend(loc="lower right", fontsize=8)
    with replacing(out) as tmp:
        fig.savefig(tmp)
    return out


MAP_HEIGHT_IN = (3.2, 12.8)
"""Smallest and largest height (in) of a 6.4 in wide map figure: a 400 x 3 area's map must
keep room for its colour bar and legends, and a 3 x 400 one must not be a 460 in tall image."""


def map_height_in(width_cells: int, height_cells: int) -> float:
    """Height (in) of a map figure 6.4 in wide: the area's aspect, within :data:`MAP_HEIGHT_IN`."""
    low, high = MAP_HEIGHT_IN
    return min(max(6.4 * height_cells / width_cells * 0.9 + 0.6, low), high)


def plot_paths(
    run_dir: str | Path,
    out: str | Path | None = None,
    vehicles: Sequence[int] | None = None,
) -> Path:
    """Plot :func:`paths_figure` of ``run_dir`` to ``out`` (default ``paths.png``); return it."""
    run_dir = Path(run_dir)
    out = Path(out) if out is not None else run_dir / "paths.png"
    fig = paths_figure(run_dir, vehicles)
    with replacing(out) as tmp:
        fig.savefig(tmp)
    return out


def paths_figure(run_dir: str | Path, vehicles: Sequence[int] | None = None) -> Figure:
    """Draw the vehicles' paths over the final uncertainty map, margin drawn.

    Start cells are marked with circles, end cells with triangles, lost vehicles with a red
    cross where they were last alive, ground-truth targets (``targets.csv``) with stars. Each
    vehicle has its colour of :mod:`bridge.views.palette` and a legend entry (with its model
    when flown). ``vehicles`` picks vehicle ids to draw (default all).
    """
    from matplotlib.lines import Line2D

    run_dir = Path(run_dir)
    resolved = _read_json(run_dir / RESOLVED_NAME)
    lx, ly, m = resolved["area"]["lx"], resolved["area"]["ly"], resolved["area"]["margin"]
    paths = read_paths(run_dir)
    ids = np.unique(paths["vehicle_id"]) if vehicles is None else np.asarray(vehicles)
    fig = _new_figure(6.4, map_height_in(lx + 2 * m, ly + 2 * m))
    ax = fig.add_subplot()
    _draw_final_map(fig, ax, run_dir, resolved)
    colours = vehicle_colours(int(ids.max(initial=-1)) + 1)[ids] / 255.0
    lw = 1.2 if paths["step"].max(initial=0) * len(ids) < 1000 else 0.6
    models = flown_models(resolved, ids)
    vehicles_key, lost_label = [], "lost"
    for colour, vid in zip(colours, ids.tolist(), strict=True):
        vehicles_key.append(Line2D([], [], color=colour, lw=2.0, label=(
            f"{vid} ({models[vid]})" if vid in models else str(vid))))
        if _draw_path(ax, paths, vid, colour, lw, lost_label):
            lost_label = "_nolegend_"  # one legend entry for every lost vehicle
    _finish_paths(fig, ax, run_dir, resolved, len(ids), vehicles_key)
    return fig


def _draw_final_map(fig: Figure, ax: Any, run_dir: Path, resolved: dict[str, Any]) -> None:
    """Draw the final map on a log scale with its colour bar (C marked), area and margin."""
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Rectangle

    lx, ly, m = resolved["area"]["lx"], resolved["area"]["ly"], resolved["area"]["margin"]
    map_file = run_dir / "final_map.npy"
    z = np.load(map_file) if map_file.exists() else np.full((lx, ly), np.nan)
    c = float(resolved["sensor"]["C"])
    floor, top = uncertainty_range(c)
    image = ax.imshow(
        np.clip(z, floor, top).T,
        origin="lower",
        extent=(-0.5, lx - 0.5, -0.5, ly - 0.5),
        cmap=UNCERTAINTY_CMAP,
        norm=LogNorm(vmin=floor, vmax=top),
        interpolation="nearest",
    )
    bar = fig.colorbar(image, ax=ax, label="final uncertainty z (log scale)", shrink=0.8)
    bar.ax.axhline(c, color="white", lw=1.5)
    bar.ax.text(1.05, c, " C", transform=bar.ax.get_yaxis_transform(), va="center", fontsize=8)
    ax.add_patch(Rectangle((-0.5, -0.5), lx, ly, fill=False, ec="black", lw=1.2))
    ax.add_patch(Rectangle((-m - 0.5, -m - 0.5), lx + 2 * m, ly + 2 * m, fill=False, ec="0.4",
                           lw=1.0, ls="--", label=f"flyable margin ({m} cell)"))


def _draw_path(
    ax: Any, paths: dict[str, NDArray[Any]], vid: int, colour: Any, lw: float, lost_label: str
) -> bool:
    """Draw vehicle ``vid``'s path, start and end (a red cross if lost); whether it was lost."""
    rows = paths["vehicle_id"] == vid
    step, x, y, alive = (paths[k][rows] for k in ("step", "x", "y", "alive"))
    order = np.argsort(step)
    x, y, alive = x[order], y[order], alive[order].astype(bool)
    live = alive if alive.any() else np.ones_like(alive)
    last = int(np.flatnonzero(live)[-1])
    ax.plot(x[: last + 1], y[: last + 1], "-", color=colour, lw=lw, alpha=0.8)
    ax.plot(x[0], y[0], "o", color=colour, ms=5, mec="black", mew=0.5)
    if alive[-1]:
        ax.plot(x[last], y[last], "^", color=colour, ms=6, mec="black", mew=0.5)
        return False
    ax.plot(x[last], y[last], "x", color="red", ms=9, mew=2.0, label=lost_label)
    return True


def _finish_paths(
    fig: Figure, ax: Any, run_dir: Path, resolved: dict[str, Any], n: int, vehicles_key: list[Any]
) -> None:
    """Add the targets, limits, labels, title and the two legends (symbols; vehicles)."""
    lx, ly, m = resolved["area"]["lx"], resolved["area"]["ly"], resolved["area"]["margin"]
    targets_file = run_dir / "targets.csv"
    if targets_file.exists():
        t = np.loadtxt(targets_file, delimiter=",", skiprows=1, usecols=(1, 2), ndmin=2)
        ax.plot(t[:, 0], t[:, 1], "*", color="white", mec="black", ms=12, label="target")
    ax.plot([], [], "o", color="0.6", mec="black", mew=0.5, label="start")
    ax.plot([], [], "^", color="0.6", mec="black", mew=0.5, label="end")
    ax.set_xlim(-m - 1, lx + m)
    ax.set_ylim(-m - 1, ly + m)
    ax.set_aspect("equal")
    ax.set_xlabel("x (cells, east)")
    ax.set_ylabel("y (cells, north)")
    ax.set_title(f"{resolved.get('name', run_dir.name)}: paths of {n} vehicles")
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=8, frameon=False)
    fig.legend(handles=vehicles_key, loc="outside right upper", fontsize=7, title="vehicles",
               title_fontsize=7, ncol=1 + (len(vehicles_key) - 1) // 25)


def flown_models(resolved: dict[str, Any], ids: NDArray[np.int64]) -> dict[int, str]:
    """Each vehicle's model from the resolved scenario's ``[flight]`` (empty when grid-only)."""
    aircraft = (resolved.get("flight") or {}).get("aircraft")
    if aircraft is None:
        return {}
    names = [aircraft] * (int(ids.max(initial=-1)) + 1) if isinstance(aircraft, str) else aircraft
    return {int(v): str(names[int(v)]) for v in ids if int(v) < len(names)}


def plot_run(run_dir: str | Path) -> list[Path]:
    """Draw both plots of a run folder: ``certainty.png`` and ``paths.png``."""
    return [plot_certainty(run_dir), plot_paths(run_dir)]


def _read_json(path: Path) -> dict[str, Any]:
    """Parse a JSON file of the run folder."""
    data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    return data
