"""Experiments: base scenario(s) x variants x parameter grid x seeds, run in parallel.

An experiment file (TOML) names base scenarios and how to vary them::

    name = "paper"
    bases = ["../paper-greedy.toml"]        # scenario files, relative to this file
    seeds = 10                               # seeds 0..9, or a list [0, 3, 7]
    workers = 2                              # local processes (default: number of cores)
    report = "paper"                         # the report: "paper", "communication", "flyability"

    [grid]                                   # every combination of these values ...
    "learning.n_train" = [15, 25, 50, 100]

    [[variants]]                             # ... for every variant (default: one, "base")
    name = "ocl-0.5"
    set = { "learning.mode" = "ocl", "learning.pi" = 0.5 }

Keys are dotted paths into the scenario (``"team.count"``, ``"sensor.eta"``,
``"flight.cell_size_m"``, ``"flight.wind.speed_mps"``); a key naming a whole table
(``strategy = { kind = "greedy" }``) replaces that table. A variant's own value of a grid key
wins over the grid (``"learning.n_train" = 0`` for greedy collapses the grid
for it; the duplicates are dropped). Every run is one scenario run through the Sec. 8
protocol (``planner.protocol``) on the grid, or, with ``flown = true`` (the bases need a
``[flight]`` section), flown: :func:`bridge.runners.flown.run_flight` with JSBSim aircraft,
each run one unit of work on the same executors, writing the same run folder as ``uavsearch
run`` (tracks, ``scheduled.csv``, ``run.rrd``, plots, ``summary.json`` with its ``flight``
section) plus the experiment's ``settings.json``; a point the pre-flight checks refuse (a
cell too small for the aircraft, a wind it cannot keep the schedule in) is a finished run
with status ``"refused"`` and the reason.

Output folder (default ``runs/experiments/<name>``, or ``--out``):

- ``runs/<run_id>/``: ``summary.json`` (the run's parameters and results), ``eval.csv``
  (evaluation phase, one row per step: ``step, certainty, total_uncertainty, scans,
  repeat_scans, abs_error_sum, n_predictions, packed_error_sum, n_packed``; the last two
  are the part of the prediction error made by vehicles sharing cell and heading with
  another, ``planner.protocol.packed``), ``paths.csv`` (evaluation phase: ``step,
  vehicle_id, x, y, heading, alive``) and ``train.csv`` (training phase: ``step,
  certainty, copies``), and ``settings.json``: the SHA-256 of the run's resolved scenario
  (``settings_sha256``, :attr:`RunSpec.settings_hash`) and that scenario. A run's folder is
  written to a temporary name and renamed when complete, so an interrupted experiment keeps
  exactly the runs that finished. A rerun skips every finished run whose stored hash matches
  its settings now, and re-runs only those whose settings changed (the experiment file was
  edited; a run folder without ``settings.json`` counts as changed): each new folder replaces
  the outdated one when it is complete, and until then the tables leave the outdated run out,
  so old results are never reported as the new settings'.
- ``runs.csv`` (one row per run) and ``certainty.csv`` (``run_id, step, certainty``), rebuilt
  from the run folders whose settings match the experiment file at the end (also after an
  interruption). When some run is not complete, ``runs.csv`` has a ``status`` column
  (``complete``, ``all-lost``: the whole team lost by the end, ``refused``, ``failed``) and a
  ``reason`` column (why it was refused or failed); a study whose runs all completed gets the
  table it always had. An interrupted run leaves no folder (it is run on the next invocation).

Failed runs (:mod:`bridge.studies.study_run`) do not stop the others. A failed run is not
finished (:func:`~bridge.studies.run_store.finished`): the next invocation retries it, since a
failure may be transient, and a success replaces its folder. The tables list failed runs with
their error and leave them out of every statistic; the reports count runs by status and list
the failures; ``uavsearch experiment`` exits 1 after writing everything.

The report (``report =``, required): ``"paper"`` (:mod:`bridge.studies.report`, the paper's
claims), ``"communication"`` (:mod:`bridge.studies.communication_report`; every run sets
``communication.range_cells`` and ``communication.loss``) or ``"flyability"``
(:mod:`bridge.studies.flyability`; the flown experiments' report, and only theirs). Runs go to
local processes or Ray (:mod:`bridge.studies.dispatch`); each run sets
``torch.set_num_threads(threads)`` (default 1) so parallel runs do not contend.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bridge.outputs.atomic import write_text
from bridge.outputs.folder_lock import claim_folder
from bridge.studies.dispatch import Progress, dispatch, no_progress
from bridge.studies.experiment_spec import ExperimentSpec, RunSpec, expand, load_experiment
from bridge.studies.run_store import RUNS_DIR, SUMMARY, failed_runs, finished
from bridge.studies.status import COMPLETE, FAILED, run_status
from bridge.studies.tables import write_csv
from flight.fleet import Executor
from planner.certainty import CERTAINTY_LEVELS

RUN_COLUMNS_FIXED = (
    "run_id",
    "base",
    "variant",
    "seed",
    "n_vehicles",
    "mode",
    "pi",
    "tie_break",
    "n_train",
    "n_eval",
    *(f"steps_to_{p}" for p in CERTAINTY_LEVELS),
    "final_certainty",
    "prediction_mae",
    "packed_share",
    "mae_packed",
    "mae_unpacked",
    "overlap_50",
    "copies",
    "wall_s",
)
"""The first columns of ``runs.csv``; ``status``/``reason``, ``comm:``, ``param:`` and ``fly:``
columns follow when some run has them."""

Note = Callable[[str], None]
"""Receives a study's one-line notes (finished runs re-run with new settings, failed runs
retried); the command line prints them on stderr."""


def _ignore(line: str) -> None:
    """Drop a note (the default of library callers and tests)."""


@dataclass(frozen=True)
class StudyOutcome:
    """What a study leaves: its folder, its failed runs and the files that list them.

    The command line turns it into the exit status.
    """

    out: Path
    failed: int
    listed_in: tuple[str, ...]


def run_study(
    path: str | Path, *, out: str | Path | None = None, executor: Executor = "local",
    workers: int | None = None, address: str | None = None, seeds: int | None = None,
    report: bool = True, progress: Progress = no_progress, note: Note = _ignore,
) -> StudyOutcome:
    """Run an experiment file (:func:`run_experiment`), then write its report unless not asked."""
    folder = run_experiment(path, out=out, executor=executor, workers=workers, address=address,
                            seeds=seeds, progress=progress, note=note)
    written = write_experiment_report(folder, load_experiment(path)) if report else None
    listed_in = ("runs.csv", *(() if written is None else (written.name,)))
    return StudyOutcome(folder, len(failed_in_tables(folder)), listed_in)


def write_experiment_report(out: Path, spec: ExperimentSpec) -> Path:
    """Write the report the experiment file names (``report =``); return its path."""
    if spec.report == "flyability":
        from bridge.studies.flyability import write_flyability_report

        return write_flyability_report(out, RUNS_DIR)
    if spec.report == "communication":
        from bridge.studies.communication_report import write_communication_report

        return write_communication_report(out)
    from bridge.studies.report import write_report

    return write_report(out)


def run_experiment(
    path: str | Path, *, out: str | Path | None = None, executor: Executor = "local",
    workers: int | None = None, address: str | None = None, limit: int | None = None,
    seeds: int | None = None, progress: Progress = no_progress, note: Note = _ignore,
) -> Path:
    """Run every run of an experiment file not yet finished with its settings, then the tables.

    Returns the output folder. ``limit`` runs at most that many new runs, ``seeds`` replaces
    the file's seeds by ``0..seeds-1`` (both for measuring on a smaller experiment).
    """
    path = Path(path)
    spec = load_experiment(path)
    if seeds is not None:
        spec = spec.model_copy(update={"seeds": seeds})
    out_dir = Path(out) if out is not None else Path("runs") / "experiments" / spec.name
    runs = expand(spec, path.parent)
    done = finished(out_dir)
    todo = [r for r in runs if done.get(r.run_id) != r.settings_hash]
    changed = [r.run_id for r in todo if r.run_id in done]
    if changed:
        note(f"{out_dir}: {len(changed)} finished run(s) were made with other settings than "
             f"{path} gives now (first: {changed[0]}); re-running them")
    retried = failed_runs(out_dir, todo)
    if retried:
        note(f"{out_dir}: {len(retried)} run(s) failed before (first: "
             f"{retried[0]['run_id']}: {retried[0].get('error')}); retrying them")
    up_to_date = len(runs) - len(todo)
    n_workers = workers or spec.workers or os.cpu_count() or 1
    with claim_folder(out_dir, resume=True):  # one experiment at a time writes here
        (out_dir / RUNS_DIR).mkdir(parents=True, exist_ok=True)
        write_text(out_dir / "experiment.toml", path.read_text(encoding="utf-8"))
        try:
            with progress(len(runs), up_to_date, spec.name) as advance:
                for _ in dispatch(todo[:limit], out_dir, executor, n_workers, address, advance):
                    pass
        finally:
            write_tables(out_dir, runs)
    return out_dir


def _row(summary: Mapping[str, Any], with_status: bool) -> dict[str, Any]:
    """Build the runs.csv row of one run summary (``with_status``: its status and reason)."""
    row = {k: summary.get(k) for k in RUN_COLUMNS_FIXED}
    for p in CERTAINTY_LEVELS:
        row[f"steps_to_{p}"] = summary.get("steps_to_certainty", {}).get(str(p))
    if with_status:
        row["status"] = run_status(summary)
        row["reason"] = summary.get("error") or summary.get("reason")
    for key, value in summary.get("communication", {}).items():
        row[f"comm:{key}"] = value
    for key, value in summary.get("params", {}).items():
        row[f"param:{key}"] = json.dumps(value) if isinstance(value, dict | list) else value
    for key, value in summary.get("flyability", {}).items():
        row[f"fly:{key}"] = value
    return row


def write_tables(out_dir: Path, runs: list[RunSpec]) -> None:
    """Rebuild ``runs.csv`` and ``certainty.csv`` from the runs recorded with their settings now.

    Failed runs are rows of ``runs.csv`` (no figures) and have no curve. The ``status`` and
    ``reason`` columns (why a run failed or was refused) are there only when some run is not
    complete, so the table of a study whose runs all completed is as it always was.
    """
    done = finished(out_dir)
    failed = {s["run_id"]: s for s in failed_runs(out_dir, runs)}
    summaries = []
    curves: list[tuple[str, int, float]] = []
    for run in runs:
        if run.run_id in failed:
            summaries.append(failed[run.run_id])
            continue
        if done.get(run.run_id) != run.settings_hash:
            continue
        folder = out_dir / RUNS_DIR / run.run_id
        summaries.append(json.loads((folder / SUMMARY).read_text(encoding="utf-8")))
        curve = folder / "eval.csv" if (folder / "eval.csv").is_file() else folder / "metrics.csv"
        if not curve.is_file():  # a refused flown point flew nothing
            continue
        with curve.open(encoding="utf-8") as f:
            for rec in csv.DictReader(f):
                curves.append((run.run_id, int(rec["step"]), float(rec["certainty"])))
    with_status = any(run_status(s) != COMPLETE for s in summaries)
    rows = [_row(s, with_status) for s in summaries]
    columns = list(RUN_COLUMNS_FIXED)
    for row in rows:
        columns.extend(k for k in row if k not in columns)
    write_csv(out_dir / "runs.csv", columns, rows)
    write_csv(out_dir / "certainty.csv", ("run_id", "step", "certainty"),
              ((r, s, f"{c:.6f}") for r, s, c in curves))


def failed_in_tables(out_dir: Path) -> list[str]:
    """List the run ids ``runs.csv`` gives as failed (the study's failures as last tabulated)."""
    path = out_dir / "runs.csv"
    if not path.is_file():
        return []
    with path.open(encoding="utf-8") as f:
        return [r["run_id"] for r in csv.DictReader(f) if r.get("status") == FAILED]
