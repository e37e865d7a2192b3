"""A study's run folders: where each run is stored, which are finished, with which settings.

A run's folder is written to a temporary name and renamed when complete
(:func:`store_run`), so an interrupted study keeps exactly the runs that finished; a run is
finished when its folder holds a summary that is not failed (:func:`finished`), and up to date
when its stored settings hash (:data:`SETTINGS`) is its settings' now.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

from bridge.studies.experiment_spec import RunSpec
from bridge.studies.status import FAILED, run_status

RUNS_DIR = "runs"
"""The study folder's folder of run folders, one per run id."""
SUMMARY = "summary.json"
"""A run's summary, in its folder."""
SETTINGS = "settings.json"
"""A run's settings hash and resolved scenario, in its folder."""


def run_folders(run: RunSpec, out_dir: str) -> tuple[Path, Path]:
    """Name the run's folder and clear the temporary one (of this process) it is written in."""
    final = Path(out_dir) / RUNS_DIR / run.run_id
    tmp = final.with_name(f".{run.run_id}.tmp{os.getpid()}")
    if tmp.exists():
        shutil.rmtree(tmp)
    return final, tmp


def read_summary(folder: Path) -> dict[str, Any]:
    """Read the summary a run folder holds (none, or unreadable: empty)."""
    try:
        data = json.loads((folder / SUMMARY).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def store_run(run: RunSpec, tmp: Path, final: Path, summary: dict[str, Any]) -> dict[str, Any]:
    """Write settings and summary into ``tmp``, then make it the run's folder; returns summary.

    A folder of the same settings that is finished (not failed) is kept over this one (another
    worker finished the same run first); any other is replaced once this one is complete.
    """
    (tmp / SETTINGS).write_text(json.dumps(
        {"settings_sha256": run.settings_hash, "scenario": run.scenario}, indent=2) + "\n",
        encoding="utf-8")
    (tmp / SUMMARY).write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    if stored_hash(final) == run.settings_hash and stored_status(final) != FAILED:
        shutil.rmtree(tmp)
    elif final.exists():
        old = final.with_name(f".{run.run_id}.old{os.getpid()}")
        final.rename(old)
        tmp.rename(final)
        shutil.rmtree(old)
    else:
        tmp.rename(final)
    return summary


def stored_hash(folder: Path) -> str | None:
    """Read the settings hash a run folder was made with (None: no folder, or none recorded)."""
    try:
        data = json.loads((folder / SETTINGS).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    value = data.get("settings_sha256") if isinstance(data, dict) else None
    return value if isinstance(value, str) else None


def stored_status(folder: Path) -> str | None:
    """Read the status of the run in ``folder`` (None: no folder, or no readable summary)."""
    summary = read_summary(folder)
    return run_status(summary) if summary else None


def recorded(out_dir: Path) -> dict[str, Path]:
    """Map the run ids with a written folder (a summary in it) to that folder."""
    root = out_dir / RUNS_DIR
    if not root.is_dir():
        return {}
    return {p.name: p for p in root.iterdir()
            if p.is_dir() and not p.name.startswith(".") and (p / SUMMARY).is_file()}


def finished(out_dir: Path) -> dict[str, str | None]:
    """Map the run ids whose folders are finished to the settings hash each was made with.

    A failed run is not finished: its folder stays (with its error) until the next invocation
    runs it again, since a failure may be transient (a resource, a worker, a flaky plug-in).
    """
    return {name: stored_hash(p) for name, p in recorded(out_dir).items()
            if stored_status(p) != FAILED}


def failed_runs(out_dir: Path, runs: list[RunSpec]) -> list[dict[str, Any]]:
    """List the summaries of the ``runs`` whose folder holds a failure with their settings now."""
    folders = recorded(out_dir)
    out = []
    for run in runs:
        folder = folders.get(run.run_id)
        if folder is not None and stored_hash(folder) == run.settings_hash:
            summary = read_summary(folder)
            if run_status(summary) == FAILED:
                out.append(summary)
    return out
