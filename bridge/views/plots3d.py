"""A static 3D picture of a flown run: the final map on the ground and the tracks above it.

Fed from the :class:`FlightRecord` only; matplotlib (Agg backend) is imported lazily. The
ground shows the final uncertainty of each searched cell on the log colour scale of the paths
map (:func:`bridge.views.plots.plot_paths`: ``C**2`` to 1, the full-search threshold ``C`` marked on
the colour bar); flown tracks are solid, planned (reference) tracks dotted, each vehicle in
its colour (:mod:`bridge.views.palette`, as in ``paths.png`` and the recording); lost
aircraft are red crosses, with a drop line to the ground and their reason.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from bridge.loop.flight_record import FlightRecord
from bridge.outputs.atomic import replacing
from bridge.views.palette import LOST_RGB, UNCERTAINTY_CMAP, uncertainty_range, vehicle_colours

if TYPE_CHECKING:
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d.axes3d import Axes3D

LOST_COLOUR = "#{:02x}{:02x}{:02x}".format(*LOST_RGB)
"""Colour of the lost-aircraft markers."""


def tracks_3d_figure(record: FlightRecord, *, title: str | None = None) -> Figure:
    """Build the 3D figure of ``record`` (flown and planned tracks over the final map)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(10, 7), dpi=110)
    ax = cast("Axes3D", fig.add_axes((0.0, 0.02, 0.86, 0.92), projection="3d"))
    ax.computed_zorder = False  # draw order: ground, tracks, then the lost-aircraft markers
    _draw_ground(fig, ax, record)
    handles = _draw_tracks(ax, record)
    _draw_losses(ax, record)
    _legends(ax, record, handles)
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_zlabel("up (m)")
    top = float(np.nanmax(record.flown["up"])) if record.flown["up"].size else 1.0
    ax.set_zlim(0.0, top * 1.1)
    ax.set_title(title or (
        f"flown tracks, {record.steps} steps of {record.dt_step_s:.1f} s, "
        f"certainty {100 * record.certainty[-1]:.1f} %"
    ), fontsize=10)
    return fig


def _draw_ground(fig: Figure, ax: Axes3D, record: FlightRecord) -> None:
    """Draw the final map on the ground (log scale, its colour bar with C) and the margin."""
    import matplotlib.pyplot as plt
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import LogNorm

    frame, area, s = record.frame, record.frame.area, record.frame.cell_size_m
    c = float(record.C)
    lo, hi = uncertainty_range(c)
    norm = LogNorm(vmin=lo, vmax=hi)
    cmap = plt.get_cmap(UNCERTAINTY_CMAP)
    ex = np.arange(area.lx + 1) * s
    ny = np.arange(area.ly + 1) * s
    ge, gn = np.meshgrid(ex, ny, indexing="ij")
    face = cmap(norm(np.clip(record.z[-1], lo, hi)))
    ax.plot_surface(ge, gn, np.zeros_like(ge), facecolors=face, shade=False,
                    rstride=1, cstride=1, linewidth=0.2, edgecolor=(1, 1, 1, 0.4), zorder=0)
    bar = fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, shrink=0.6, pad=0.1,
                       label="final uncertainty z per cell (log scale; searched at z <= C)")
    bar.ax.axhline(c, color="white", lw=1.5)
    bar.ax.yaxis.set_ticks([c], labels=[f"C = {c:g}"], minor=True)
    e0, e1, n0, n1 = frame.flyable_bounds()
    ax.plot([e0, e1, e1, e0, e0], [n0, n0, n1, n1, n0], [0, 0, 0, 0, 0], color="0.6", lw=0.8,
            ls="--")


def _draw_tracks(ax: Axes3D, record: FlightRecord) -> list[Any]:
    """Draw each aircraft's flown and planned track and start; return its legend entries."""
    from matplotlib.lines import Line2D

    lost = {x.vehicle_id: x for x in record.losses}
    handles: list[Any] = []
    palette = vehicle_colours(int(record.ids.max(initial=-1)) + 1) / 255.0
    flown, planned = record.flown, record.planned
    for k, vid in enumerate(int(i) for i in record.ids):
        colour = palette[vid]
        sel = flown["vehicle_id"] == vid
        ax.plot(flown["east"][sel], flown["north"][sel], flown["up"][sel], color=colour, lw=1.2)
        psel = planned["vehicle_id"] == vid
        ax.plot(planned["east"][psel], planned["north"][psel], planned["up"][psel],
                color=colour, lw=0.9, ls=":", alpha=0.9)
        if sel.any():
            ax.scatter(flown["east"][sel][:1], flown["north"][sel][:1], flown["up"][sel][:1],
                       color=colour, marker="o", s=18)
        label = f"{vid} ({record.models[k]})"
        if vid in lost:
            label += f", lost at {lost[vid].time_s:.0f} s"
        handles.append(Line2D([], [], color=colour, lw=2.0, label=label))
    return handles


def _draw_losses(ax: Axes3D, record: FlightRecord) -> None:
    """Mark each lost aircraft: a cross where it was lost, a drop line and its reason."""
    for loss in record.losses:
        ax.plot([loss.east, loss.east], [loss.north, loss.north], [0.0, loss.up],
                color=LOST_COLOUR, lw=0.8, ls="--", zorder=4)
        ax.scatter([loss.east], [loss.north], [loss.up], color=LOST_COLOUR, marker="x", s=90,
                   linewidths=2.0, depthshade=False, zorder=5)
        ax.text(loss.east, loss.north, loss.up, f"   {loss.vehicle_id}: {loss.reason}",
                color=LOST_COLOUR, fontsize=7, zorder=5)


def _legends(ax: Axes3D, record: FlightRecord, handles: list[Any]) -> None:
    """Add the two legends: what the line styles and markers mean, and the vehicles."""
    from matplotlib.lines import Line2D

    key = [
        Line2D([], [], color="0.2", lw=1.2, label="flown track"),
        Line2D([], [], color="0.2", lw=0.9, ls=":", label="planned (reference)"),
        Line2D([], [], color="0.2", marker="o", ls="", markersize=4, label="start"),
        Line2D([], [], color="0.6", lw=0.8, ls="--", label="area + margin"),
    ]
    if record.losses:
        key.append(Line2D([], [], color=LOST_COLOUR, marker="x", ls="", markersize=8,
                          markeredgewidth=2.0, label=f"aircraft lost ({len(record.losses)})"))
    first = ax.legend(handles=key, loc="upper left", fontsize=7, title="tracks",
                      title_fontsize=7)
    ax.add_artist(first)
    ax.legend(handles=handles, loc="upper right", fontsize=7, title="vehicles",
              title_fontsize=7, ncol=1 if len(handles) <= 8 else 2)


def plot_tracks_3d(record: FlightRecord, path: Path, *, title: str | None = None) -> Path:
    """Write :func:`tracks_3d_figure` of ``record`` as a PNG to ``path``; returns the path."""
    import matplotlib.pyplot as plt

    fig = tracks_3d_figure(record, title=title)
    with replacing(path) as tmp:
        fig.savefig(tmp)
    plt.close(fig)
    return path
