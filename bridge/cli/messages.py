"""Lines ``uavsearch`` prints about a finished run, shared by the grid and flown commands."""

from __future__ import annotations

import signal
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from bridge.process import stop_signal


def stopped_line(out: Path) -> str:
    """Say a run was stopped (Ctrl-C, or the signal named) and where its finished steps are."""
    signum = stop_signal()
    how = ("interrupted" if signum in (None, signal.SIGINT)
           else f"stopped by {signal.Signals(signum).name}")
    return f"{how}: the finished steps are in {out}"


def protocol_line(summary: dict[str, Any]) -> str | None:
    """Say what a ``[learning]`` run did (Sec. 8 protocol), or None for a run without one."""
    p = summary.get("protocol")
    if p is None:
        return None
    trained = (f"trained {p['n_train']} steps on the grid (learning.n_train, cells reset after "
               f"{p['reset_after_visits']} visits)" if p["n_train"] else "nothing to train")
    return (f"[learning]: {trained}, then searched {p['n_eval']} steps (learning.n_eval) with "
            f"learning off; train.csv")


def place_lines(summary: dict[str, Any]) -> list[str]:
    """Lines on POS, cells a place leaves out and airspace violations, when the run has them."""
    lines = []
    if "steps_to_pos" in summary:
        reached = ", ".join(f"{k}%: {v}" for k, v in summary["steps_to_pos"].items())
        lines.append(f"steps to probability of success (POS) {reached}")
    area = summary.get("area")
    if area is not None:
        lost = area["unreachable_cells"]
        lines.append(f"area: {area['cells_of_interest']} cells of interest, "
                     f"{area.get('blocked_cells', 0)} blocked by keep-outs, {len(lost)} "
                     f"unreachable from the starts{': ' + str(lost) if lost else ''}")
    airspace = (summary.get("flight") or {}).get("airspace")
    if airspace is not None:
        entries = "; ".join(f"uav_{e['vehicle_id']} {e['time_in_s']:.1f}-{e['time_out_s']:.1f} s"
                            for e in airspace["entries"])
        lines.append(f"airspace violations: {airspace['samples']} flown samples inside keep-outs"
                     + (f" ({entries})" if entries else ""))
    return lines


def result_lines(out: object, summary: dict[str, Any], who: str = "vehicle") -> list[str]:
    """List what every finished run prints: where it wrote, what ``[learning]`` did, the figures.

    ``who`` names the team's members in the all-lost remark ("vehicle", "aircraft"); a flown
    summary adds its flight time.
    """
    s = summary
    reached = ", ".join(f"{k}%: {v}" for k, v in s["steps_to_certainty"].items())
    lost = f" (every {who} lost)" if s["status"] == "all-lost" else ""
    lines = [f"wrote {out}{lost}"]
    if (line := protocol_line(s)) is not None:
        lines.append(line)
    flown = f" ({s['flight']['flight_time_s']:.0f} s of flight)" if "flight" in s else ""
    lines.append(f"final certainty {s['final_certainty']:.4f} after {s['steps_run']} steps"
                 f"{flown}; steps to certainty {reached}")
    return lines


def failed_runs_line(failed: int, out: Path, listed_in: Sequence[str], error_file: str) -> str:
    """Say that ``failed`` runs of a study failed, where they are listed and their tracebacks.

    The study went on with its other runs and wrote its tables; a rerun retries the failed ones.
    """
    tables = " and ".join(str(out / name) for name in listed_in)
    return (f"error: {failed} run(s) failed, the others went on (listed with their errors in "
            f"{tables}; tracebacks in {out / 'runs'}/<run_id>/{error_file}; a rerun retries "
            "them)")
