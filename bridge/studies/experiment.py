"""Experiments: base scenario(s) x variants x parameter grid x seeds, run in parallel.

An experiment file (TOML) names base scenarios and how to vary them::

    name = "paper"
    bases = ["../paper-greedy.toml"]        # scenario files, relative to this file
    seeds = 10                               # seeds 0..9, or a list [0, 3, 7]
    workers = 2                              # local processes (default: number of cores)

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
with status ``"refused"`` and the reason. The flown experiment's report is the flyability
report (:mod:`bridge.studies.flyability`).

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

Failed runs. A run that raises an ordinary exception (a solver, a trim, a plug-in, an aircraft
model misbehaving; not KeyboardInterrupt or SystemExit, which stop the experiment as before)
does not stop the others: its folder is written with ``summary.json`` ``"status": "failed"``,
``error`` (``"<type>: <message>"``, one line), ``error_type`` and ``traceback`` naming
``error.txt``, the full traceback, beside whatever the run wrote before (a flown run's
finished steps). A worker process that dies is recorded the same way for the run it held
(:func:`_run_local` finds which). A failed run is not finished (:func:`finished`): the next
invocation retries it, since a failure may be transient, and a success replaces its folder.
The tables list failed runs with their error and leave them out of every statistic; the
reports count runs by status and list the failures; ``uavsearch experiment`` exits 1 after
writing everything, with one line saying how many runs failed and where their errors are.

Executors: local processes (``concurrent.futures.ProcessPoolExecutor``; ``workers = 1`` runs
in this process) with a tqdm progress bar, or Ray (``--executor ray``; the optional ``ray``
extra, imported only then; ``--address`` joins a cluster, otherwise a local one is started).
Each run sets ``torch.set_num_threads(threads)`` (default 1) so parallel runs do not contend.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import itertools
import json
import os
import shutil
import sys
import time
import traceback
from collections import deque
from collections.abc import Callable, Generator, Iterator, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    StrictInt,
    StrictStr,
    ValidationError,
)

from bridge.config.files import read_document
from bridge.config.scenario import (
    Scenario,
    ScenarioError,
    load_scenario,
    scenario_from_dict,
)
from bridge.outputs.atomic import write_text
from bridge.outputs.communication import CommLog
from bridge.outputs.folder_lock import claim_folder
from bridge.process import raise_if_stopping
from bridge.studies.status import ALL_LOST, COMPLETE, ERROR_FILE, FAILED, REFUSED, run_status
from flight.fleet import EXECUTORS, Executor
from planner.certainty import CERTAINTY_LEVELS, steps_to

if TYPE_CHECKING:
    from planner.protocol import ProtocolResult

RUNS_DIR = "runs"
SUMMARY = "summary.json"
SETTINGS = "settings.json"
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


class ExperimentError(ScenarioError):
    """An experiment file the schema refuses; one-line message naming field and value."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Variant(_Model):
    """``[[variants]]``: a named set of scenario overrides."""

    name: StrictStr = Field(
        pattern=r"^[A-Za-z0-9._-]+$", description="a name of letters, digits, . _ -"
    )
    set: dict[str, Any] = Field(default_factory=dict, description="a table of dotted key = value")


class ExperimentSpec(_Model):
    """A whole experiment file, validated."""

    name: StrictStr = Field(
        pattern=r"^[A-Za-z0-9._-]+$", description="a name of letters, digits, . _ -"
    )
    description: StrictStr = ""
    bases: tuple[StrictStr, ...] = Field(min_length=1, description="a list of scenario files")
    seeds: StrictInt | tuple[StrictInt, ...] = Field(
        default=10, description="a number of seeds n (0..n-1) or a list of seeds"
    )
    workers: StrictInt | None = Field(default=None, ge=1, description="an integer >= 1")
    threads: StrictInt = Field(default=1, ge=1, description="torch threads per run, >= 1")
    grid: dict[str, list[Any]] = Field(default_factory=dict, description="dotted key = [values]")
    variants: tuple[Variant, ...] = Field(default=(Variant(name="base"),))
    flown: StrictBool = Field(
        default=False, description="true (fly every run with JSBSim) or false (grid only)"
    )

    @property
    def seed_list(self) -> list[int]:
        """The seeds to run."""
        if isinstance(self.seeds, int):
            return list(range(self.seeds))
        return list(self.seeds)


@dataclass(frozen=True)
class RunSpec:
    """One run of an experiment: a fully resolved scenario (as a dict) and its identity."""

    run_id: str
    base: str
    variant: str
    seed: int
    params: dict[str, Any]
    scenario: dict[str, Any]
    base_dir: str
    threads: int = 1
    flown: bool = False

    @property
    def settings_hash(self) -> str:
        """SHA-256 of the resolved scenario (canonical JSON) and, when flown, that it is."""
        settings = {"flown": True, "scenario": self.scenario} if self.flown else self.scenario
        text = json.dumps(settings, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode("utf-8")).hexdigest()


def load_experiment(path: str | Path) -> ExperimentSpec:
    """Read and validate an experiment file; raises ExperimentError with a one-line message."""
    path = Path(path)
    data = read_document(path, noun="experiment", holding="a TOML experiment file",
                         error=ExperimentError)
    try:
        return ExperimentSpec.model_validate(data)
    except ValidationError as err:
        first = err.errors(include_url=False)[0]
        where = ".".join(str(p) for p in first["loc"])
        if first["type"] == "missing":  # the input is the whole enclosing table: not shown
            raise ExperimentError(f"{path}: {where}: required key missing") from None
        raise ExperimentError(f"{path}: {where} = {first.get('input')!r}: {first['msg']}") from None


def set_path(data: dict[str, Any], dotted: str, value: Any) -> None:
    """Set ``data["a"]["b"] = value`` for ``dotted = "a.b"``, creating tables on the way."""
    parts = dotted.split(".")
    node = data
    for part in parts[:-1]:
        child = node.get(part)
        if child is None:
            child = {}
            node[part] = child
        if not isinstance(child, dict):
            raise ExperimentError(f"{dotted}: {part} is not a table in the scenario")
        node = child
    node[parts[-1]] = value


def _slug(value: Any) -> str:
    """Short file-name-safe rendering of a parameter value."""
    text = json.dumps(value, sort_keys=True) if isinstance(value, dict | list) else str(value)
    keep = "".join(c if c.isalnum() or c in "._-" else "_" for c in text)
    return keep[:40]


def _superseded(key: str, overrides: Mapping[str, Any]) -> bool:
    """Whether a variant's overrides set ``key`` itself or a table holding it."""
    return any(key == k or key.startswith(k + ".") for k in overrides)


def expand(spec: ExperimentSpec, experiment_dir: Path) -> list[RunSpec]:
    """All runs of the experiment, in a fixed order; raises ScenarioError for a bad override."""
    runs: list[RunSpec] = []
    seen: set[str] = set()
    keys = sorted(spec.grid)
    combos = list(itertools.product(*(spec.grid[k] for k in keys))) if keys else [()]
    for base in spec.bases:
        base_path = (experiment_dir / base).resolve()
        scenario = load_scenario(base_path)
        base_data = scenario.dump(mode="json")
        for variant in spec.variants:
            for combo in combos:
                live = [k for k in keys if not _superseded(k, variant.set)]
                params = {k: v for k, v in zip(keys, combo, strict=True) if k in live}
                params.update(variant.set)
                for seed in spec.seed_list:
                    data = json.loads(json.dumps(base_data))
                    for key, value in params.items():
                        set_path(data, key, value)
                    data["seed"] = seed
                    grid_part = "-".join(f"{k.split('.')[-1]}{_slug(params[k])}" for k in live)
                    run_id = "-".join(
                        p for p in (scenario.name, variant.name, grid_part, f"s{seed}") if p
                    )
                    if run_id in seen:
                        continue
                    seen.add(run_id)
                    checked = scenario_from_dict(data, source=run_id, base_dir=base_path.parent)
                    runs.append(
                        RunSpec(
                            run_id=run_id,
                            base=scenario.name,
                            variant=variant.name,
                            seed=seed,
                            params=params,
                            scenario=checked.dump(mode="json"),
                            base_dir=str(base_path.parent),
                            threads=spec.threads,
                            flown=spec.flown,
                        )
                    )
    return runs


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
    with (folder / "eval.csv").open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(EVAL_COLUMNS)
        for r in result.eval:
            w.writerow(
                (
                    r.step,
                    f"{r.certainty:.6f}",
                    f"{r.total_uncertainty:.6f}",
                    r.scans,
                    r.repeat_scans,
                    f"{r.abs_error_sum:.6f}",
                    r.n_predictions,
                    f"{r.packed_error_sum:.6f}",
                    r.n_packed,
                )
            )
    with (folder / "paths.csv").open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(("step", "vehicle_id", "x", "y", "heading", "alive"))
        for r in result.eval:
            for i in range(len(r.x)):
                w.writerow((r.step, i, int(r.x[i]), int(r.y[i]), int(r.o[i]), int(r.alive[i])))
    with (folder / "train.csv").open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(("step", "certainty", "copies"))
        for t in result.train:
            w.writerow((t.step, f"{t.certainty:.6f}", t.copies))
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
    final, tmp = _folders(run, out_dir)
    start = time.perf_counter()
    try:
        fields = _fly_run(run, tmp) if run.flown else _search_run(run, tmp)
    except Exception as err:
        raise_if_stopping()  # an error a stop caused (a solver cut short) is the stop
        fields = failure_fields(run, tmp, err)
    return _store(run, tmp, final, _summary(run, time.perf_counter() - start, fields))


def record_failure(run: RunSpec, out_dir: Path, err: Exception) -> dict[str, Any]:
    """Write ``run`` as failed by ``err`` raised outside it (its worker died, Ray lost it).

    Called by the executors in the experiment's own process; returns the failed summary.
    """
    final, tmp = _folders(run, str(out_dir))
    return _store(run, tmp, final, _summary(run, None, failure_fields(run, tmp, err)))


def _folders(run: RunSpec, out_dir: str) -> tuple[Path, Path]:
    """Name the run's folder and clear the temporary one (of this process) it is written in."""
    final = Path(out_dir) / RUNS_DIR / run.run_id
    tmp = final.with_name(f".{run.run_id}.tmp{os.getpid()}")
    if tmp.exists():
        shutil.rmtree(tmp)
    return final, tmp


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
    fields = _partial_summary(folder)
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


def one_line(err: BaseException) -> str:
    """Render an exception's message on one line (``"(no message)"`` when it has none)."""
    return " ".join(str(err).split()) or "(no message)"


def _partial_summary(folder: Path) -> dict[str, Any]:
    """Read the summary a run folder holds (none, or unreadable: empty)."""
    try:
        data = json.loads((folder / SUMMARY).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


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


def _store(run: RunSpec, tmp: Path, final: Path, summary: dict[str, Any]) -> dict[str, Any]:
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
    except ScenarioError as err:
        folder.mkdir(parents=True)
        fields: dict[str, Any] = {"status": REFUSED, "reason": str(err)}
    else:
        result = run_flight(scenario, folder, progress=False, profile=profile)
        fields = dict(result.summary)
    fields["mode"] = "flown"
    fields["flyability"] = flyability_row(fields, scenario)
    return fields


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
    summary = _partial_summary(folder)
    return run_status(summary) if summary else None


def _recorded(out_dir: Path) -> dict[str, Path]:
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
    return {name: stored_hash(p) for name, p in _recorded(out_dir).items()
            if stored_status(p) != FAILED}


def failed_runs(out_dir: Path, runs: list[RunSpec]) -> list[dict[str, Any]]:
    """List the summaries of the ``runs`` whose folder holds a failure with their settings now."""
    folders = _recorded(out_dir)
    out = []
    for run in runs:
        folder = folders.get(run.run_id)
        if folder is not None and stored_hash(folder) == run.settings_hash:
            summary = _partial_summary(folder)
            if run_status(summary) == FAILED:
                out.append(summary)
    return out


def _run_local(
    runs: list[RunSpec], out_dir: Path, workers: int, progress: Callable[[], None]
) -> Iterator[dict[str, Any]]:
    """Yield summaries as runs finish, on ``workers`` local processes (1: this process).

    A worker process that dies (a crash in native code, the OOM killer) breaks its pool: the
    runs it held are run again one at a time, each in a pool of its own, so only the run that
    kills its worker is recorded failed, and the rest go on in a fresh pool.
    """
    if workers == 1:
        for run in runs:
            yield execute_run(run, str(out_dir))
            progress()
        return
    queue = deque(runs)
    while queue:
        caught = yield from _pool_pass(queue, out_dir, workers, progress)
        for run in caught:
            yield from _pool_pass(deque([run]), out_dir, 1, progress)


def _pool_pass(
    queue: deque[RunSpec], out_dir: Path, workers: int, progress: Callable[[], None]
) -> Generator[dict[str, Any], None, list[RunSpec]]:
    """Run ``queue`` on one process pool until it is empty or the pool breaks.

    At most ``workers`` runs are handed to the pool at a time, so a break catches only those.
    Returns the runs caught by a break of a pool of several workers (unknown which killed it);
    in a pool of one, the run is the one that broke it and is recorded failed.
    """
    with ProcessPoolExecutor(max_workers=workers) as pool:
        running: dict[Future[dict[str, Any]], RunSpec] = {}
        caught: list[RunSpec] = []
        try:
            while running or (queue and not caught):
                while queue and not caught and len(running) < workers:
                    run = queue.popleft()
                    running[pool.submit(execute_run, run, str(out_dir))] = run
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for fut in done:
                    run = running.pop(fut)
                    try:
                        summary = fut.result()
                    except BrokenProcessPool as err:
                        if workers > 1:
                            caught.append(run)
                            continue
                        summary = record_failure(run, out_dir, err)
                    except Exception as err:  # outside the run: e.g. it could not be sent
                        summary = record_failure(run, out_dir, err)
                    yield summary
                    progress()
        finally:
            for fut in running:
                fut.cancel()
    return caught


def _run_ray(
    runs: list[RunSpec],
    out_dir: Path,
    address: str | None,
    workers: int,
    progress: Callable[[], None],
) -> Iterator[dict[str, Any]]:
    """Yield summaries as runs finish on Ray (a local cluster unless ``address`` is given).

    A run Ray cannot deliver (its worker died, its node was lost) is recorded failed.
    """
    from bridge.runners.executors import ray_session

    with ray_session(workers, address, missing=ExperimentError) as ray:
        remote = ray.remote(num_cpus=1)(execute_run)
        of = {remote.remote(run, str(out_dir)): run for run in runs}
        pending = list(of)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                try:
                    summary = ray.get(ref)
                except Exception as err:
                    summary = record_failure(of[ref], out_dir, err)
                yield summary
                progress()


def dispatch(
    runs: list[RunSpec],
    out_dir: Path,
    executor: str,
    workers: int,
    address: str | None,
    progress: Callable[[], None],
) -> Iterator[dict[str, Any]]:
    """Run ``runs`` on ``executor`` ("local" or "ray"), yielding each summary as it finishes.

    Each run's folder is written atomically by :func:`execute_run`, so an interrupted study
    keeps exactly its finished runs; experiments and the benchmark share this machinery.
    """
    if executor == "ray":
        return _run_ray(runs, out_dir, address, workers, progress)
    if executor == "local":
        return _run_local(runs, out_dir, workers, progress)
    raise ExperimentError(f"executor = {executor!r}: expected one of {EXECUTORS}")


def run_experiment(
    path: str | Path,
    *,
    out: str | Path | None = None,
    executor: Executor = "local",
    workers: int | None = None,
    address: str | None = None,
    progress_bar: bool = True,
    limit: int | None = None,
    seeds: int | None = None,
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
        sys.stderr.write(
            f"{out_dir}: {len(changed)} finished run(s) were made with other settings than "
            f"{path} gives now (first: {changed[0]}); re-running them\n")
    retried = failed_runs(out_dir, todo)
    if retried:
        sys.stderr.write(f"{out_dir}: {len(retried)} run(s) failed before (first: "
                         f"{retried[0]['run_id']}: {retried[0].get('error')}); retrying them\n")
    up_to_date = len(runs) - len(todo)
    if limit is not None:
        todo = todo[:limit]
    n_workers = workers or spec.workers or os.cpu_count() or 1
    with claim_folder(out_dir, resume=True):  # one experiment at a time writes here
        _run_all(path, spec, out_dir, runs, todo, up_to_date, executor, n_workers, address,
                 progress_bar)
    return out_dir


def _run_all(
    path: Path, spec: ExperimentSpec, out_dir: Path, runs: list[RunSpec], todo: list[RunSpec],
    up_to_date: int, executor: Executor, n_workers: int, address: str | None,
    progress_bar: bool,
) -> None:
    """Run ``todo`` into the claimed ``out_dir`` with a progress bar, then rebuild the tables."""
    from tqdm import tqdm

    (out_dir / RUNS_DIR).mkdir(parents=True, exist_ok=True)
    write_text(out_dir / "experiment.toml", path.read_text(encoding="utf-8"))
    bar = tqdm(
        total=len(runs),
        initial=up_to_date,
        desc=spec.name,
        unit="run",
        disable=not progress_bar,
    )
    try:
        for _ in dispatch(todo, out_dir, executor, n_workers, address, lambda: bar.update(1)):
            pass
    finally:
        bar.close()
        write_tables(out_dir, runs)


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
    with (out_dir / "runs.csv").open("w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    with (out_dir / "certainty.csv").open("w", newline="", encoding="utf-8") as f:
        writer_c = csv.writer(f)
        writer_c.writerow(("run_id", "step", "certainty"))
        writer_c.writerows((r, s, f"{c:.6f}") for r, s, c in curves)


def failed_in_tables(out_dir: Path) -> list[str]:
    """List the run ids ``runs.csv`` gives as failed (the study's failures as last tabulated)."""
    path = out_dir / "runs.csv"
    if not path.is_file():
        return []
    with path.open(encoding="utf-8") as f:
        return [r["run_id"] for r in csv.DictReader(f) if r.get("status") == FAILED]


__all__ = [
    "EXECUTORS",
    "ExperimentError",
    "ExperimentSpec",
    "RunSpec",
    "ScenarioError",
    "StudyOutcome",
    "dispatch",
    "execute_run",
    "expand",
    "failed_in_tables",
    "failed_runs",
    "finished",
    "load_experiment",
    "record_failure",
    "run_experiment",
    "write_tables",
]


def add_experiment_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``uavsearch experiment``."""
    parser.add_argument("experiment", type=Path, help="experiment file (.toml)")
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default: runs/experiments/<name>)"
    )
    parser.add_argument(
        "--executor", choices=EXECUTORS, default="local", help="local processes (default) or ray"
    )
    parser.add_argument(
        "--workers", type=int, default=None, help="parallel runs (default: the file's, or cores)"
    )
    parser.add_argument("--address", default=None, help="Ray cluster address (default: local)")
    parser.add_argument("--seeds", type=int, default=None, help="use seeds 0..N-1 instead")
    parser.add_argument("--no-report", action="store_true", help="skip figures and report.md")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


@dataclass(frozen=True)
class StudyOutcome:
    """What a study command leaves: its folder, its failed runs and the files that list them.

    The command line turns it into the exit status (``bridge.cli.main.study_status``).
    """

    out: Path
    failed: int
    listed_in: tuple[str, ...]


def cmd_experiment(args: argparse.Namespace) -> StudyOutcome:
    """Run ``uavsearch experiment``: the runs, the tables, then the report; print the folder."""
    if args.workers is not None and args.workers < 1:
        raise ExperimentError(f"--workers = {args.workers}: expected an integer >= 1")
    out = run_experiment(
        args.experiment,
        out=args.out,
        executor=args.executor,
        workers=args.workers,
        address=args.address,
        progress_bar=not args.quiet,
        seeds=args.seeds,
    )
    report = None if args.no_report else _write_report(out, load_experiment(args.experiment))
    sys.stdout.write(f"{out}\n")
    listed_in = ("runs.csv", *(() if report is None else (report.name,)))
    return StudyOutcome(out, len(failed_in_tables(out)), listed_in)


def _write_report(out: Path, spec: ExperimentSpec) -> Path:
    """Write the experiment's report: flyability (flown), communication, or the paper's."""
    from bridge.studies.communication_report import (
        is_communication_experiment,
        write_communication_report,
    )

    if spec.flown:
        from bridge.studies.flyability import write_flyability_report

        return write_flyability_report(out, RUNS_DIR)
    if is_communication_experiment(out):
        return write_communication_report(out)
    from bridge.studies.report import write_report

    return write_report(out)
