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

from bridge.cli.messages import place_lines, result_lines, stopped_line
from bridge.config.scenario import Scenario, ScenarioError, load_scenario
from bridge.outputs.folder_lock import Claim

VIEW_HINT = "rerun {path}"
"""How to open a recording by hand (the rerun viewer ships with rerun-sdk), ``rerun`` on PATH."""


def run_flown(args: argparse.Namespace, scenario: Scenario, claim: Claim) -> int:
    """Fly a scenario that has ``[flight]`` into the claimed run folder; print what it wrote."""
    from bridge.cli.exits import stopped_status
    from bridge.loop.preflight import preflight
    from bridge.outputs.flight_files import FLIGHT_FILES
    from bridge.process import stop_signal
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


def area_line(scenario: Scenario) -> str | None:
    """One line on what a place leaves out (blocked, outside, unreachable cells), or None."""
    from bridge.build import area_report

    report = area_report(scenario)
    if report is None:
        return None
    lost = report["unreachable_cells"]
    return (f"area: {report['cells_of_interest']} of {report['cells']} cells of interest, "
            f"{report.get('blocked_cells', 0)} blocked by keep-outs, "
            f"{report.get('cells_outside_polygon', 0)} mostly outside the polygon; "
            f"{len(lost)} cells of interest unreachable from the starts"
            + (f" (Prop. 1 cannot hold for them): {lost}" if lost else ""))


def cmd_validate(args: argparse.Namespace) -> int:
    """Print whether every planner turn is flyable (and fly them with --fly); 1 if not."""
    from bridge.loop.preflight import preflight
    from bridge.loop.remedies import remedies
    from bridge.loop.validate import (
        check_scenario,
        flight_to_validate,
        fly_check,
        format_checks,
        format_fly_checks,
        validate_report,
    )

    scenario = load_scenario(args.scenario)
    spec = flight_to_validate(scenario)
    profile = preflight(scenario, source=str(args.scenario))
    checks = check_scenario(scenario, profile)
    flown = None
    if args.fly or args.missions:
        from tqdm import tqdm

        from bridge.loop.missions import mission_flights

        quiet = not sys.stderr.isatty()  # bars for a person watching, not for logs or pipes
        extra = None
        if args.missions:
            with tqdm(total=args.missions, unit="mission", desc="missions",
                      disable=quiet) as bar:
                extra = mission_flights(scenario, profile, args.missions,
                                        progress=lambda k: bar.update(1))
        with tqdm(unit="route", desc="routes", disable=quiet) as bar:

            def step(done: int, total: int) -> None:
                bar.total = total
                bar.update(done - bar.n)

            flown = fly_check(scenario, profile, extra=extra, progress=step)
    fixes = [] if flown is None else remedies(scenario, profile, flown)
    ok = all(c.flyable for c in checks) and all(c.within_limits for c in flown or [])
    if args.json:
        print(json.dumps(validate_report(spec, profile, checks, flown,
                                         [dataclasses.asdict(f) for f in fixes]), indent=2))
        return 0 if ok else 1
    print(f"{scenario.name}: cell {spec.cell_size_m:g} m, step {profile.dt_step_s:.2f} s, "
          f"box +-{spec.tolerance_share * spec.cell_size_m / 2:.0f} m")
    print(format_checks(checks))
    if (line := area_line(scenario)) is not None:
        print(line)
    if flown is not None:
        print()
        print("flown: the worst manoeuvres the planner may order (start, edge, reversal, "
              "approach, open and random-walk routes, and windows of the planner's own searches "
              "at other seeds)" + (f", and {args.missions} whole missions at other seeds"
                                   if args.missions else ""))
        print(format_fly_checks(flown))
    for f in fixes:
        to = ("fly another model" if f.setting == "flight.aircraft" else
              "no value tried passes" if f.suggested is None else f"set {f.suggested:g}")
        now = f"{f.current:g}" if isinstance(f.current, float) else f.current
        print(f"margin used up: {f.setting} = {now}: {to} ({f.why})")
    print("verdict:", "flyable" if ok else "NOT flyable as configured")
    return 0 if ok else 1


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
    from bridge.outputs.flight_files import FLIGHT_FILES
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

