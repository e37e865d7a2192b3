"""One run of a study: run (or fly) it, write its run folder, record it when it fails.

:func:`execute_run` is top-level and picklable, so process pools and Ray call it. A run that
raises an ordinary exception (a solver, a trim, a plug-in, an aircraft model misbehaving; not
KeyboardInterrupt or SystemExit, which stop the study) does not stop the others: its folder is
written with ``summary.json`` ``"status": "failed"``, ``error`` (``"<type>: <message>"``, one
line), ``error_type`` and ``traceback`` naming :data:`~bridge.studies.status.ERROR_FILE`, the
full traceback, beside whatever the run wrote before (a flown run's finished steps).
"""

from __future__ import annotations

import time
import traceback
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bridge.config.errors import one_line
from bridge.config.scenario import InputError, Scenario, scenario_from_dict
from bridge.outputs.communication import CommLog
from bridge.process import raise_if_stopping
from bridge.studies.experiment_spec import RunSpec
from bridge.studies.run_store import read_summary, run_folders, store_run
from bridge.studies.status import ALL_LOST, ERROR_FILE, FAILED, REFUSED
from bridge.studies.tables import write_csv
from planner.certainty import CERTAINTY_LEVELS, steps_to

if TYPE_CHECKING:
    from planner.protocol import ProtocolResult

EVAL_COLUMNS = (
    "step",
    "certainty",
    "total_uncertainty",
    "scans",
    "repeat_scans",
    "abs_error_sum",
    "n_predictions",
    "packed_error_sum",
    "n_packed",
)
"""Columns of a grid run's ``eval.csv``, one row per evaluation step."""


def run_protocol_scenario(scenario: Scenario) -> tuple[ProtocolResult, dict[str, Any]]:
    """Run a scenario through the Sec. 8 protocol; returns the result and its summary fields.

    Built by :func:`bridge.build.build_search`, as ``uavsearch run`` builds it (look-ahead,
    estimator, losses, targets). Without ``[learning]`` there is no training and ``steps``
    evaluation steps.
    """
    from bridge.build import build_search, strategy_label
    from planner.protocol import ProtocolSettings, run_protocol

    parts = build_search(scenario)
    protocol = parts.protocol or ProtocolSettings(n_train=0, n_eval=parts.steps)
    tracker, sense_rng = parts.targets, parts.sense_rng
    observe = None if tracker is None else (
        lambda rec: tracker.observe(rec.counts, rec.step, sense_rng))
    result = run_protocol(parts.team, parts.z_prior, parts.strategy, parts.params, parts.rng,
                          protocol, parts.estimator, parts.losses, observe, parts.communication)
    learning = scenario.learning
    learned = scenario.strategy.estimator_kind == "learned" and learning is not None
    summary = {
        "n_vehicles": scenario.team.n_vehicles,
        "lx": scenario.grid.lx,
        "ly": scenario.grid.ly,
        "mode": strategy_label(scenario),
        "pi": learning.pi if learned and learning is not None and learning.mode == "ocl" else None,
        "tie_break": scenario.strategy.tie_break,
        "n_train": protocol.n_train,
        "n_eval": protocol.n_eval,
        "steps_to_certainty": {str(p): steps_to(result.eval, p) for p in CERTAINTY_LEVELS},
        "final_certainty": result.eval[-1].certainty,
        "prediction_mae": result.prediction_mae,
        "packed_share": result.packed_share,
        "mae_packed": result.mae_split()[0],
        "mae_unpacked": result.mae_split()[1],
        "overlap_50": result.overlap_until(0.5),
        "copies": int(getattr(parts.estimator, "copies", 0)),
    }
    if tracker is not None:
        from bridge.outputs.targets import targets_summary

        summary["targets"] = targets_summary(tracker)
    return result, summary


def write_run_tables(result: ProtocolResult, folder: Path, lx: int, ly: int) -> dict[str, Any]:
    """Write ``eval.csv``, ``paths.csv``, ``train.csv``, ``communication.csv`` into ``folder``.

    Returns the communication summary (``bridge.outputs.communication``).
    """
    with CommLog(folder, (lx, ly)) as log:
        for r in result.eval:
            if r.comms is not None:
                log.add(r.step, r.certainty, r.comms, r.scans, r.repeat_scans)
        comm = log.summary()
    write_csv(folder / "eval.csv", EVAL_COLUMNS, (
        (r.step, f"{r.certainty:.6f}", f"{r.total_uncertainty:.6f}", r.scans, r.repeat_scans,
         f"{r.abs_error_sum:.6f}", r.n_predictions, f"{r.packed_error_sum:.6f}", r.n_packed)
        for r in result.eval))
    write_csv(folder / "paths.csv", ("step", "vehicle_id", "x", "y", "heading", "alive"), (
        (r.step, i, int(r.x[i]), int(r.y[i]), int(r.o[i]), int(r.alive[i]))
        for r in result.eval for i in range(len(r.x))))
    write_csv(folder / "train.csv", ("step", "certainty", "copies"),
              ((t.step, f"{t.certainty:.6f}", t.copies) for t in result.train))
    return comm


def execute_run(run: RunSpec, out_dir: str) -> dict[str, Any]:
    """Run one experiment run and write its folder atomically; returns its summary.

    Top-level and picklable so process pools and Ray can call it. A run that raises an
    ordinary exception is written as a failed run (:func:`failure_fields`), so the other runs
    of the study go on; KeyboardInterrupt and SystemExit (Ctrl-C, SIGTERM) carry on as before,
    leaving no folder, and so does an error raised while a stop is under way.
    """
    import torch

    torch.set_num_threads(run.threads)
    final, tmp = run_folders(run, out_dir)
    start = time.perf_counter()
    try:
        fields = _fly_run(run, tmp) if run.flown else _search_run(run, tmp)
    except Exception as err:
        raise_if_stopping()  # an error a stop caused (a solver cut short) is the stop
        fields = failure_fields(run, tmp, err)
    return store_run(run, tmp, final, _summary(run, time.perf_counter() - start, fields))


def record_failure(run: RunSpec, out_dir: Path, err: Exception) -> dict[str, Any]:
    """Write ``run`` as failed by ``err`` raised outside it (its worker died, Ray lost it).

    Called by the executors in the experiment's own process; returns the failed summary.
    """
    final, tmp = run_folders(run, str(out_dir))
    return store_run(run, tmp, final, _summary(run, None, failure_fields(run, tmp, err)))


def _search_run(run: RunSpec, folder: Path) -> dict[str, Any]:
    """Run a grid-only run through the Sec. 8 protocol into the new folder; its summary fields.

    A team all lost by the end has ``status = "all-lost"``; a complete run's fields name no
    status (as before statuses were recorded, so its ``summary.json`` is unchanged).
    """
    scenario = scenario_from_dict(run.scenario, source=run.run_id, base_dir=run.base_dir)
    result, fields = run_protocol_scenario(scenario)
    folder.mkdir(parents=True)
    comm = write_run_tables(result, folder, scenario.grid.lx, scenario.grid.ly)
    if scenario.communication is not None:
        fields["communication"] = comm
    if not result.eval[-1].alive.any():
        fields["status"] = ALL_LOST
    return fields


def _fly_run(run: RunSpec, folder: Path) -> dict[str, Any]:
    """Fly a flown run into the new folder; its summary fields (:func:`_fly`)."""
    return _fly(scenario_from_dict(run.scenario, source=run.run_id, base_dir=run.base_dir),
                folder)


def failure_fields(run: RunSpec, folder: Path, err: Exception) -> dict[str, Any]:
    """Record ``err`` ending ``run`` in ``folder``: the traceback file and the summary fields.

    The fields: ``status = "failed"``, ``error`` (``"<type>: <message>"`` on one line),
    ``error_type`` and ``traceback`` (the file name, :data:`ERROR_FILE`). What the run wrote
    before it failed stays in the folder (a flown run's finished steps, with the summary its
    run folder wrote, whose fields are kept). A flown run's summary also gets its flyability
    row (status ``"failed"``, the error as reason, no flight figures: a partial flight's are
    not the point's) when its scenario can be built.
    """
    folder.mkdir(parents=True, exist_ok=True)
    (folder / ERROR_FILE).write_text("".join(traceback.format_exception(err)), encoding="utf-8")
    fields = read_summary(folder)
    fields.update(status=FAILED, error=f"{type(err).__name__}: {one_line(err)}",
                  error_type=type(err).__name__, traceback=ERROR_FILE)
    if run.flown:
        fields["mode"] = "flown"
        scenario = _scenario_or_none(run)
        if scenario is not None:
            from bridge.studies.flyability import flyability_row

            unflown = {k: v for k, v in fields.items() if k != "flight"}  # figures: none
            fields["flyability"] = flyability_row(unflown, scenario)
    return fields


def _scenario_or_none(run: RunSpec) -> Scenario | None:
    """Build the run's scenario, or None when it cannot be (then the failure says why)."""
    try:
        return scenario_from_dict(run.scenario, source=run.run_id, base_dir=run.base_dir)
    except Exception:
        return None


def _summary(run: RunSpec, wall_s: float | None, fields: dict[str, Any]) -> dict[str, Any]:
    """Compose a run's ``summary.json``: identity and parameters, wall time (s), ``fields``."""
    return {
        "run_id": run.run_id,
        "base": run.base,
        "variant": run.variant,
        "seed": run.seed,
        "params": run.params,
        "wall_s": wall_s,
        **fields,
    }


def _fly(scenario: Scenario, folder: Path) -> dict[str, Any]:
    """Fly ``scenario`` into the new run folder ``folder``; its summary with the flyability row.

    A scenario the pre-flight checks refuse gets a folder with ``status = "refused"`` and
    the reason (a point of the study, not an error of the experiment).
    """
    from bridge.loop.preflight import preflight
    from bridge.runners.flown import run_flight
    from bridge.studies.flyability import flyability_row

    try:
        profile = preflight(scenario, source=scenario.name)
    except InputError as err:
        folder.mkdir(parents=True)
        fields: dict[str, Any] = {"status": REFUSED, "reason": str(err)}
    else:
        result = run_flight(scenario, folder, progress=False, profile=profile)
        fields = dict(result.summary)
    fields["mode"] = "flown"
    fields["flyability"] = flyability_row(fields, scenario)
    return fields
