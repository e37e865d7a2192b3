"""A static 3D picture of a flown run: the final map on the ground and the flown tracks above it.

Fed from the :class:`FlightRecord` only; matplotlib (Agg backend) is imported lazily.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bridge.flight_outputs import FlightRecord
from bridge.recording import PALETTE, uncertainty_colours


def plot_tracks_3d(record: FlightRecord, path: Path, *, title: str | None = None) -> Path:
    """Write a PNG of the flown (solid) and planned (dotted) tracks over the final map."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frame, area, s = record.frame, record.frame.area, record.frame.cell_size_m
    fig = plt.figure(figsize=(9, 7), dpi=110)
    ax = fig.add_subplot(projection="3d")
    ex = np.arange(area.lx + 1) * s
    ny = np.arange(area.ly + 1) * s
    ge, gn = np.meshgrid(ex, ny, indexing="ij")
    face = uncertainty_colours(record.z[-1], record.C).astype(np.float64) / 255.0
    ax.plot_surface(ge, gn, np.zeros_like(ge), facecolors=face, shade=False,
                    rstride=1, cstride=1, linewidth=0.2, edgecolor=(1, 1, 1, 0.4))
    e0, e1, n0, n1 = frame.flyable_bounds()
    ax.plot([e0, e1, e1, e0, e0], [n0, n0, n1, n1, n0], [0, 0, 0, 0, 0], color="0.6", lw=0.8,
            ls="--", label="area + margin")
    for k, vid in enumerate(int(i) for i in record.ids):
        colour = PALETTE[k % len(PALETTE)] / 255.0
        sel = record.flown["vehicle_id"] == vid
        ax.plot(record.flown["east"][sel], record.flown["north"][sel], record.flown["up"][sel],
                color=colour, lw=1.2, label=f"{vid} ({record.models[k]})")
        psel = record.planned["vehicle_id"] == vid
        ax.plot(record.planned["east"][psel], record.planned["north"][psel],
                record.planned["up"][psel], color=colour, lw=0.6, ls=":")
        if sel.any():
            ax.scatter(record.flown["east"][sel][:1], record.flown["north"][sel][:1],
                       record.flown["up"][sel][:1], color=colour, marker="o", s=18)
    for loss in record.losses:
        ax.scatter([loss.east], [loss.north], [loss.up], color="red", marker="x", s=80)
        ax.text(loss.east, loss.north, loss.up, f" {loss.vehicle_id}: {loss.reason}",
                color="red", fontsize=7)
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_zlabel("up (m)")
    top = float(np.nanmax(record.flown["up"])) if record.flown["up"].size else 1.0
    ax.set_zlim(0.0, top * 1.1)
    ax.set_title(title or (
        f"flown tracks, {record.steps} steps of {record.dt_step_s:.1f} s, "
        f"certainty {100 * record.certainty[-1]:.1f} %"
    ), fontsize=10)
    ax.legend(loc="upper left", fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
