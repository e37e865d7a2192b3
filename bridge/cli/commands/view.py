"""``uavsearch view``: open a flown run's rerun recording in the viewer, or say how to."""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from bridge.cli.commands.command import Command
from bridge.cli.exits import EXIT_FAILED
from bridge.config.scenario import InputError

VIEW_HINT = "rerun {path}"
"""How to open a recording by hand (the rerun viewer ships with rerun-sdk), ``rerun`` on PATH."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``uavsearch view``."""
    parser.add_argument("run_dir", type=Path, help="a flown run's folder (holding run.rrd)")
    parser.add_argument(
        "--no-spawn", action="store_true", help="only print how to open the recording"
    )


def has_display() -> bool:
    """Whether a graphical display looks available (X11/Wayland, or macOS/Windows)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def run(args: argparse.Namespace) -> int:
    """Check a run's recording reads, then open it in the viewer (or say how); 1 if it fails."""
    from bridge.outputs.flight_files import FLIGHT_FILES
    from bridge.views.recording import check_recording

    path = Path(args.run_dir)
    rrd = path if path.suffix == ".rrd" else path / FLIGHT_FILES["recording"]
    if not rrd.is_file():
        raise InputError(
            f"{args.run_dir}: no recording {rrd.name} here; expected the folder of a flown run "
            "(uavsearch run SCENARIO with a [flight] section)"
        )
    try:
        recording_id = check_recording(rrd)
    except ValueError as err:
        raise InputError(f"{rrd}: not a readable rerun recording ({err})") from None
    viewer = _viewer_command()
    if args.no_spawn or not has_display() or viewer is None:
        why = ("no display found" if not has_display() else
               "rerun viewer not found" if viewer is None else "not spawning the viewer")
        hint = (VIEW_HINT.format(path=rrd) if viewer is None or shutil.which("rerun")
                else " ".join([*viewer, str(rrd)]))
        print(f"{why}; open the recording with:\n  {hint}")
        print("(or drag the file into the viewer at https://app.rerun.io)")
        return 0
    failure = _spawn_viewer([*viewer, str(rrd)])
    if failure is not None:
        print(f"error: the rerun viewer did not open {rrd}: {failure}", file=sys.stderr)
        return EXIT_FAILED
    print(f"opened {rrd} (recording {recording_id}) in the rerun viewer")
    return 0


VIEWER_CHECK_S = 3.0
"""How long ``view`` watches the viewer it started for an early failure, s."""

VIEWERS: list[subprocess.Popen[bytes]] = []
"""Viewers this process started and left running: held, so that none is collected (and warned
about) while it runs; the viewer outlives the command on purpose."""


def _spawn_viewer(command: list[str]) -> str | None:
    """Start the viewer detached; return why it failed within :data:`VIEWER_CHECK_S`, or None.

    A viewer still running then (or done with status 0, e.g. handed to a running viewer) has
    opened the recording; its stderr goes to an unnamed temporary file, read only on failure.
    """
    with tempfile.TemporaryFile() as errors:
        try:
            proc = subprocess.Popen(command, start_new_session=True, stdin=subprocess.DEVNULL,
                                    stdout=subprocess.DEVNULL, stderr=errors)
        except OSError as err:
            return f"cannot start {command[0]} ({err.strerror})"
        try:
            status = proc.wait(timeout=VIEWER_CHECK_S)
        except subprocess.TimeoutExpired:
            VIEWERS.append(proc)
            return None
        if status == 0:
            return None
        errors.seek(0)
        lines = errors.read().decode("utf-8", "replace").strip().splitlines()
    last = f": {lines[-1].strip()}" if lines else ""
    return f"it exited with status {status}{last}"


def _viewer_command() -> list[str] | None:
    """Find the rerun viewer: ``rerun`` on PATH, else ``python -m rerun``."""
    exe = shutil.which("rerun")
    if exe is not None:
        return [exe]
    try:
        import importlib.util

        if importlib.util.find_spec("rerun") is not None:
            return [sys.executable, "-m", "rerun"]
    except (ImportError, ValueError):
        return None
    return None


COMMAND = Command(
    name="view",
    help="open a flown run's rerun recording (or print how to)",
    description=(
        "Open RUN_DIR/run.rrd (3D tracks over the grid, the uncertainty map over time, "
        "planned waypoints, lost-aircraft markers) in the rerun viewer when a display is "
        "available (and --no-spawn is not given); otherwise print the command that opens "
        "it: rerun RUN_DIR/run.rrd, or python -m rerun RUN_DIR/run.rrd when rerun is not "
        "on PATH. RUN_DIR may also be the .rrd file itself."
    ),
    add_arguments=add_arguments,
    run=run,
    examples=("uavsearch view runs/quickstart-7",),
)
"""``uavsearch view``."""
