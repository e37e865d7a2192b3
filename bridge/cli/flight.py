"""The flight side of the ``uavsearch`` command line: flown ``run``, ``validate`` and ``view``.

:mod:`bridge.cli.main` registers these; heavy modules (JSBSim, CasADi, rerun) are imported inside
the command functions, so ``uavsearch --help`` stays fast.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from bridge.cli.messages import place_lines, result_lines, stopped_line
from bridge.config.scenario import Scenario, ScenarioError, load_scenario
from bridge.outputs.claim import Claim

if TYPE_CHECKING:
    from bridge.loop.preflight import FlightProfile
    from bridge.validation.flown_routes import FlyCheck

VIEW_HINT = "rerun {path}"
"""How to open a recording by hand (the rerun viewer ships with rerun-sdk), ``rerun`` on PATH."""


def run_flown(args: argparse.Namespace, scenario: Scenario, claim: Claim) -> int:
    """Fly a scenario that has ``[flight]`` into the claimed run folder; print what it wrote."""
    from bridge.cli.exits import stopped_status
    from bridge.loop.preflight import preflight
    from bridge.outputs.flight_records import FLIGHT_FILES
    from bridge.outputs.signals import stop_signal
    from bridge.runners.flown import run_flight

    out = claim.path
    profile = preflight(scenario, source=str(args.scenario))
    try:
        result = run_flight(
            scenario, claim, progress=not args.quiet, plots=not args.no_plots,
            workers=getattr(args, "workers", None), executor=getattr(args, "executor", "local"),
            address=getattr(args, "address", None), profile=profile,
        )
    except KeyboardInterrupt:
        print(stopped_line(out), file=sys.stderr)
        return stopped_status(stop_signal())
    s = result.summary
    f = s["flight"]
    print("\n".join(result_lines(out, s, who="aircraft")))
    lost = "; ".join(f"{x['vehicle_id']}: {x['reason']} at {x['time_s']:.0f} s" for x in f["lost"])
    print(
        f"scheduled cell visits flown {100 * f['visit_share_flown']:.2f} % "
        f"({f['scheduled_visits']} visits); fallbacks {f['fallbacks']['fallbacks']} of "
        f"{f['fallbacks']['solves']} solves; steps to 98 % flown {f['steps_to_98_flown']} vs "
        f"grid-only {f['steps_to_98_grid_only']}; lost: {lost or 'none'}"
    )
    for line in place_lines(s):
        print(line)
    print(f"mission exports (QGC .plan, WPL, KML, GeoJSON, ACMI): {out / 'mission'}")
    print(f"3D tracks: {out / FLIGHT_FILES['tracks_png']}; recording: uavsearch view {out}")
    return 0


def add_validate(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``uavsearch validate``."""
    parser.add_argument("scenario", type=Path, help="scenario file with a [flight] section")
    parser.add_argument(
        "--fly", action="store_true",
        help="also fly a route of the worst turns and report the realised figures",
    )
    parser.add_argument(
        "--missions", type=_missions, default=0, metavar="N",
        help=f"with --fly (implied), also fly N whole missions of the scenario at other seeds "
        f"(0..{MAX_MISSIONS}, default 0): a sample of what the full closed loop does, each "
        "costing a run's flight; their figures count with the routes'",
    )
    parser.add_argument(
        "--json", action="store_true",
        help="print the report as JSON (flown figures under the keys of a flown summary's "
        "flight.envelope and flight.cross_track_m)",
    )


MAX_MISSIONS = 64
"""Most whole missions ``validate --missions`` flies."""


def _missions(text: str) -> int:
    """Parse ``--missions``: an integer 0..:data:`MAX_MISSIONS`."""
    try:
        n = int(text)
    except ValueError:
        n = -1
    if not 0 <= n <= MAX_MISSIONS:
        raise argparse.ArgumentTypeError(f"expected an integer 0..{MAX_MISSIONS}, got {text!r}")
    return n


def cmd_validate(args: argparse.Namespace) -> int:
    """Print whether every planner turn is flyable (and fly them with --fly); 1 if not."""
    from bridge.cli.validate_text import report_lines
    from bridge.loop.preflight import preflight
    from bridge.validation.remedies import remedies
    from bridge.validation.report import flyable_as_configured, validate_report
    from bridge.validation.turn_geometry import check_scenario, flight_to_validate

    scenario = load_scenario(args.scenario)
    spec = flight_to_validate(scenario)
    profile = preflight(scenario, source=str(args.scenario))
    checks = check_scenario(scenario, profile)
    flown = _fly_validation(args, scenario, profile) if args.fly or args.missions else None
    fixes = [] if flown is None else remedies(scenario, profile, flown)
    ok = flyable_as_configured(checks, flown)
    if args.json:
        print(json.dumps(validate_report(spec, profile, checks, flown,
                                         [dataclasses.asdict(f) for f in fixes]), indent=2))
    else:
        print("\n".join(report_lines(scenario, profile, checks, flown, fixes, args.missions, ok)))
    return 0 if ok else 1


def _fly_validation(
    args: argparse.Namespace, scenario: Scenario, profile: FlightProfile
) -> list[FlyCheck]:
    """Fly ``validate --fly``'s routes and ``--missions`` whole missions, with progress bars."""
    from tqdm import tqdm

    from bridge.validation.flown_routes import fly_check
    from bridge.validation.whole_missions import mission_flights

    quiet = not sys.stderr.isatty()  # bars for a person watching, not for logs or pipes
    extra = None
    if args.missions:
        with tqdm(total=args.missions, unit="mission", desc="missions", disable=quiet) as bar:
            extra = mission_flights(scenario, profile, args.missions,
                                    progress=lambda k: bar.update(1))
    with tqdm(unit="route", desc="routes", disable=quiet) as bar:

        def step(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)

        return fly_check(scenario, profile, extra=extra, progress=step)


def add_view(parser: argparse.ArgumentParser) -> None:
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


def cmd_view(args: argparse.Namespace) -> int:
    """Check a run's recording reads, then open it in the viewer (or say how); 1 if it fails."""
    from bridge.cli.exits import EXIT_FAILED
    from bridge.outputs.flight_records import FLIGHT_FILES
    from bridge.views.recording import check_recording

    path = Path(args.run_dir)
    rrd = path if path.suffix == ".rrd" else path / FLIGHT_FILES["recording"]
    if not rrd.is_file():
        raise ScenarioError(
            f"{args.run_dir}: no recording {rrd.name} here; expected the folder of a flown run "
            "(uavsearch run SCENARIO with a [flight] section)"
        )
    try:
        recording_id = check_recording(rrd)
    except ValueError as err:
        raise ScenarioError(f"{rrd}: not a readable rerun recording ({err})") from None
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

