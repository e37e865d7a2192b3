"""The benchmark suite: every strategy on every scenario of ``scenarios/suite/`` over seeds.

``uavsearch benchmark [--strategies ...] [--seeds N] [--executor ray]`` runs, for each suite
scenario, each strategy (the scenario's ``[strategy]`` replaced, its ``tie_break`` kept) on
seeds ``0 .. N-1``, with the experiment machinery (:func:`bridge.studies.experiment.dispatch`:
local processes or Ray, one atomically written folder per run, a rerun skips finished runs).
A run that fails is recorded as in an experiment (status ``"failed"``, ``error.txt``), left
out of the table, listed in ``benchmark.md`` and retried by the next invocation; the command
then exits 1.

Per scenario and strategy (``benchmark.csv``, ``benchmark.md``, ``benchmark.png``):

- steps to 50 / 75 / 90 / 98 % certainty: mean over the seeds that reached it, with a 95 %
  interval ``mean +- t(0.975, n-1) s / sqrt(n)`` (and how many reached it when not all did);
- ``ratio_98``: that mean over the *scan-count bound*, the first step by which the live team
  could have made the fewest scans that reach the level at all
  (:func:`planner.search_time.scan_bound_steps`: one scan per live vehicle per step, the start
  scan included, scans spent on the largest ``z`` first);
- ``repeat_share``: repeat scans over all scans up to the step reaching 98 % (the whole run
  when not reached), a repeat being a scan of a cell scanned before or a second simultaneous
  scan of a fresh cell (``planner.protocol.EvalStep``);
- ``decisions_per_s``: live-vehicle decisions over the run's wall time (the whole search:
  deciding, scanning, records; the only figure that depends on the machine).

Strategy names: ``greedy``, ``cooperative`` (uniform estimator), ``random``, ``lawnmower``,
``greedy-q2`` (plan-ahead q = 2), ``claims`` (``planner.claims``, depth 3, one exchange),
``sequential`` (the centralised reference, ``n - 1`` exchanges per step), and
``plugin:package.module:Factory`` for a plug-in with default settings.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from bridge.config.scenario import (
    InputError,
    Scenario,
    load_scenario,
    scenario_from_dict,
)
from bridge.config.strategy_kinds import BENCHMARK_STRATEGIES
from bridge.studies.dispatch import Progress, dispatch, no_progress
from bridge.studies.experiment_spec import RunSpec
from bridge.studies.run_store import RUNS_DIR, SUMMARY, failed_runs, finished
from bridge.studies.stats import interval
from bridge.studies.tables import markdown_table, write_csv
from planner.certainty import CERTAINTY_LEVELS

SUITE_DIR = Path("scenarios") / "suite"
"""Default folder of the suite's scenario files (relative to the working directory)."""

STRATEGIES = BENCHMARK_STRATEGIES
"""Built-in strategies by benchmark name, as ``[strategy]`` tables: the strategy registry's."""

DEFAULT_STRATEGIES = ("greedy", "cooperative", "random", "lawnmower", "greedy-q2", "claims",
                      "sequential")

LABELS = {"sequential": "sequential (reference: centralised, n-1 exchanges/step)"}
"""Labels of rows that are not decentralised strategies."""

def strategy_table(name: str) -> dict[str, Any]:
    """Return the ``[strategy]`` table of a benchmark strategy name; InputError if unknown."""
    if name.startswith("plugin:"):
        return {"kind": "plugin", "plugin": name.removeprefix("plugin:")}
    if name not in STRATEGIES:
        raise InputError(f"--strategies {name}: expected one of {', '.join(STRATEGIES)} or "
                         "plugin:package.module:Factory")
    return dict(STRATEGIES[name])


def _safe(name: str) -> str:
    """File-name-safe rendering of a strategy name."""
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in name)


def suite_scenarios(suite: Path) -> list[Path]:
    """List the suite's scenario files, sorted; InputError when there are none."""
    files = sorted(suite.glob("*.toml"))
    if not files:
        raise InputError(f"--suite {suite}: no scenario files (*.toml) there")
    return files


def plan_runs(files: list[Path], strategies: list[str], seeds: int) -> list[RunSpec]:
    """One run per scenario x strategy x seed, every scenario checked before anything runs."""
    runs = []
    for path in files:
        base = load_scenario(path)
        for name in strategies:
            data = base.model_dump(mode="json")
            data["strategy"] = strategy_table(name) | {"tie_break": base.strategy.tie_break}
            for seed in range(seeds):
                run_id = f"{base.name}--{_safe(name)}--s{seed}"
                checked = scenario_from_dict(dict(data, seed=seed), source=f"{path} ({name})",
                                             base_dir=path.parent)
                runs.append(RunSpec(run_id=run_id, base=base.name, variant=name, seed=seed,
                                    params={"strategy": name},
                                    scenario=checked.model_dump(mode="json"),
                                    base_dir=str(path.parent)))
    return runs


def bounds(scenario: Scenario) -> dict[int, int | None]:
    """Scan-count bound (steps) per certainty level of a scenario's live team."""
    from planner.search_time import scan_bound_steps

    live = np.full(scenario.steps + 1, scenario.team.n_vehicles, dtype=np.int64)
    for loss in scenario.losses:
        live[loss.step:] -= 1
    z0 = scenario.initial_map()
    return {p: scan_bound_steps(z0, scenario.sensor.eta, p / 100, live)
            for p in CERTAINTY_LEVELS}


def _run_figures(folder: Path) -> tuple[float, float]:
    """Repeat-scan share (up to 98 %) and live-vehicle decisions per second of one run."""
    summary = json.loads((folder / SUMMARY).read_text(encoding="utf-8"))
    end = summary["steps_to_certainty"].get("98")
    scans = repeats = 0
    with (folder / "eval.csv").open(encoding="utf-8") as f:
        for row in csv.DictReader(f):
            if end is None or int(row["step"]) <= end:
                scans += int(row["scans"])
                repeats += int(row["repeat_scans"])
    decisions = 0
    with (folder / "paths.csv").open(encoding="utf-8") as f:
        last = int(summary["n_eval"])
        decisions = sum(int(r["alive"]) for r in csv.DictReader(f) if int(r["step"]) < last)
    wall = float(summary["wall_s"])
    return (repeats / scans if scans else math.nan,
            decisions / wall if wall > 0 else math.nan)


def aggregate(out_dir: Path, runs: list[RunSpec]) -> list[dict[str, Any]]:
    """Rows of the suite table from the finished runs (missing and failed runs are left out)."""
    done = finished(out_dir)
    groups: dict[tuple[str, str], list[RunSpec]] = {}
    for run in runs:
        if run.run_id in done:
            groups.setdefault((run.base, run.variant), []).append(run)
    rows = []
    scenario_bounds: dict[str, dict[int, int | None]] = {}
    for (base, name), members in groups.items():
        if base not in scenario_bounds:
            first = members[0]
            scenario_bounds[base] = bounds(scenario_from_dict(first.scenario,
                                                              base_dir=first.base_dir))
        row: dict[str, Any] = {"scenario": base, "strategy": LABELS.get(name, name),
                               "seeds": len(members)}
        figures = []
        for run in members:
            folder = out_dir / RUNS_DIR / run.run_id
            summary = json.loads((folder / SUMMARY).read_text(encoding="utf-8"))
            figures.append((summary["steps_to_certainty"], *_run_figures(folder)))
        for p in CERTAINTY_LEVELS:
            got = [f[0][str(p)] for f in figures if f[0][str(p)] is not None]
            mean, half = interval(got) if got else (math.nan, math.nan)
            row[f"steps_{p}"] = round(mean, 2)
            row[f"ci95_{p}"] = round(half, 2)
            row[f"reached_{p}"] = len(got)
            row[f"bound_{p}"] = scenario_bounds[base][p]
        bound98 = scenario_bounds[base][98]
        row["ratio_98"] = round(row["steps_98"] / bound98, 3) if bound98 else math.nan
        row["repeat_share"] = round(float(np.nanmean([f[1] for f in figures])), 4)
        row["decisions_per_s"] = round(float(np.nanmean([f[2] for f in figures])), 0)
        rows.append(row)
    return rows


def markdown(rows: list[dict[str, Any]]) -> str:
    """Render the suite table as markdown: steps (mean +- 95 %), ratio, repeats, speed."""
    head = ["scenario", "strategy", "seeds", *(f"steps to {p} %" for p in CERTAINTY_LEVELS),
            "bound 98 %", "ratio 98 %", "repeat scans", "decisions/s"]
    cells = [[r["scenario"], r["strategy"], r["seeds"],
              *(_steps_cell(r, p) for p in CERTAINTY_LEVELS), r["bound_98"],
              "" if math.isnan(r["ratio_98"]) else f"{r['ratio_98']:.3f}",
              f"{100 * r['repeat_share']:.1f} %", f"{r['decisions_per_s']:.0f}"] for r in rows]
    return markdown_table(head, cells) + "\n"


def _steps_cell(row: dict[str, Any], level: int) -> str:
    """One table cell: mean steps to ``level`` % +- the 95 % half-width, and how many reached it."""
    reached = row[f"reached_{level}"]
    if reached == 0:
        return "not reached"
    text = f"{row[f'steps_{level}']:.1f} ± {row[f'ci95_{level}']:.1f}"
    return text + (f" ({reached}/{row['seeds']})" if reached < row["seeds"] else "")


def failures_markdown(failed: list[dict[str, Any]]) -> str:
    """Render the failed runs, left out of the table, with their errors (none: "")."""
    if not failed:
        return ""
    lines = [f"\n## Failed runs ({len(failed)}, left out of the table; a rerun retries them)\n"]
    lines += [f"- `{s['run_id']}` ({s['base']}, {s['variant']}, seed {s['seed']}): "
              f"{s.get('error')} (traceback: {RUNS_DIR}/{s['run_id']}/{s.get('traceback')})"
              for s in failed]
    return "\n".join(lines) + "\n"


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    """Plot steps to 98 % per strategy, one panel per scenario, 95 % intervals, bound dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    fig, axes = plt.subplots(1, len(scenarios), figsize=(4.5 * len(scenarios), 4), squeeze=False)
    for ax, name in zip(axes[0], scenarios, strict=True):
        mine = [r for r in rows if r["scenario"] == name and r["reached_98"] > 0]
        ax.errorbar(range(len(mine)), [r["steps_98"] for r in mine],
                    yerr=[r["ci95_98"] for r in mine], fmt="o", capsize=4)
        ax.set_xticks(range(len(mine)), [r["strategy"].split(" ")[0] for r in mine],
                      rotation=45, ha="right")
        bound = next((r["bound_98"] for r in rows if r["scenario"] == name), None)
        if bound:
            ax.axhline(bound, ls="--", color="grey", label="scan-count bound")
            ax.legend(loc="upper right")
        ax.set_title(name)
        ax.set_ylabel("steps to 98 % certainty")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_benchmark(
    *,
    suite: Path = SUITE_DIR,
    strategies: list[str] | None = None,
    seeds: int = 10,
    out: Path | None = None,
    executor: str = "local",
    workers: int | None = None,
    address: str | None = None,
    progress: Progress = no_progress,
    figure: bool = True,
) -> tuple[Path, list[dict[str, Any]], list[dict[str, Any]]]:
    """Run every unfinished run of the suite, then write ``benchmark.csv``, ``.md``, ``.png``.

    Returns the folder, the table's rows and the summaries of the runs that failed (a failed
    run does not stop the others; it is left out of the table, listed in ``benchmark.md``
    and retried by the next invocation).
    """
    names = list(strategies or DEFAULT_STRATEGIES)
    out_dir = out if out is not None else Path("runs") / "benchmark"
    runs = plan_runs(suite_scenarios(suite), names, seeds)
    done = finished(out_dir)
    todo = [r for r in runs if r.run_id not in done]
    (out_dir / RUNS_DIR).mkdir(parents=True, exist_ok=True)
    n_workers = workers or os.cpu_count() or 1
    with progress(len(runs), len(runs) - len(todo), "benchmark") as advance:
        for _ in dispatch(todo, out_dir, executor, n_workers, address, advance):
            pass
    rows = aggregate(out_dir, runs)
    failed = failed_runs(out_dir, runs)
    if rows:
        write_csv(out_dir / "benchmark.csv", list(rows[0]), rows)
        if figure:
            plot(rows, out_dir / "benchmark.png")
    if rows or failed:
        (out_dir / "benchmark.md").write_text(markdown(rows) + failures_markdown(failed),
                                              encoding="utf-8")
    return out_dir, rows, failed
