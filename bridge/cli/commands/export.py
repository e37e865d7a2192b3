"""``uavsearch export``: a flown run's mission/ folder (QGC .plan, WPL, KML, GeoJSON, ACMI)."""

from __future__ import annotations

import argparse
from pathlib import Path

from bridge.cli.commands.command import Command


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``uavsearch export``."""
    parser.add_argument("run_dir", metavar="RUN_FOLDER", help="the folder of a flown run")


def run(args: argparse.Namespace) -> int:
    """Write RUN_FOLDER/mission/ (QGC .plan, WPL, KML, GeoJSON, Tacview ACMI) and list it."""
    from bridge.runners.export import export_run

    files = export_run(args.run_dir)
    print(f"wrote {len(files)} files in {Path(args.run_dir) / 'mission'}: " + ", ".join(files))
    return 0


COMMAND = Command(
    name="export",
    help="write a flown run's mission/ folder: QGC .plan, WPL, KML, GeoJSON, Tacview ACMI",
    description=(
        "From a flown run folder's scenario, summary and track tables, write "
        "RUN_FOLDER/mission/: uav_<id>.plan (QGroundControl plan: one MAV_CMD_NAV_WAYPOINT "
        "per planned cell, area-plus-margin and keep-outs as geofence polygons), "
        "uav_<id>.waypoints (MAVLink WPL 110), mission.kml and mission.geojson (area, "
        "keep-outs, planned and flown 3D tracks, lost aircraft) and tracks.acmi (Tacview "
        "ACMI 2.2). Every flown run writes the same folder itself."
    ),
    add_arguments=add_arguments,
    run=run,
    examples=("uavsearch export runs/place-flight-3",),
)
"""``uavsearch export``."""
