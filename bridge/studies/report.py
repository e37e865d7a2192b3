"""Figures, tables and ``report.md`` of the paper experiment (Sec. 8, Figs. 5-9), from its output.

Reads what :mod:`bridge.studies.experiment` wrote (``runs.csv``, ``certainty.csv``, the run
folders; grouped by :mod:`bridge.studies.paper_runs`) and writes, into the same folder, PNGs
with mean and spread over seeds, CSV tables and ``report.md``, which checks the paper's
findings one by one with our numbers. What it groups:

- every run by its tie-break rule (``strategy.tie_break``: "random" or "first"); each claim
  gets a verdict per rule, each figure a panel or line style per rule;
- *curves* (Figs. 5, 7) are runs of the largest team in the experiment, keyed by variant and
  training length; greedy has no training (``n_train = 0``) and is drawn on every panel;
- *paths* (Figs. 8, 9) are the variants whose name starts with ``paths-`` (smaller teams).

Steps to X % are censored when a run does not reach X % within its evaluation phase; the
tables give how many runs reached it and average only those (marked ``>`` when some did not).
Comparisons use Welch's t statistic over seeds; the verdict rules are written in the report.
The prediction-error table splits the error into predictions made inside packs (vehicles
sharing cell and heading) and elsewhere. Failed runs (``runs.csv`` status ``"failed"``) are
left out of every table, figure and verdict; the report counts the runs by status and lists
the failed ones with their error. The figures are drawn by :mod:`bridge.studies.paper_figures`,
the verdicts decided by :mod:`bridge.studies.paper_claims`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from bridge.studies.paper_claims import pct, verdicts
from bridge.studies.paper_figures import write_figures
from bridge.studies.paper_runs import PaperRuns, identical_over_seeds
from bridge.studies.run_table import failed_section, status_line, tabled_status
from bridge.studies.stats import stat
from bridge.studies.tables import markdown_table, write_csv
from planner.certainty import CERTAINTY_LEVELS

STEPS_COLUMNS = ("tie_break", "variant", "n_train", "level", "mean", "std", "reached", "runs")
"""Columns of ``steps_to.csv``: steps to each level per rule, variant and training length."""
MAE_COLUMNS = ("tie_break", "variant", "n_train", "mae_mean", "mae_std", "packed_share",
               "mae_packed", "mae_unpacked", "runs")
"""Columns of ``prediction_mae.csv``: the prediction error, all and split by packs."""


def steps_table(rep: PaperRuns) -> list[dict[str, Any]]:
    """Tabulate steps to 50/75/90/98 % per rule, variant and training length."""
    rows = []
    for rule, label, n_train in rep.cells():
        group = rep.group(label, n_train, rule)
        for p in CERTAINTY_LEVELS:
            s = stat(r.steps_to[p] for r in group)
            rows.append(
                {
                    "tie_break": rule,
                    "variant": label,
                    "n_train": n_train,
                    "level": p,
                    "mean": s.mean,
                    "std": s.std,
                    "reached": s.reached,
                    "runs": s.total,
                }
            )
    return rows

def mae_table(rep: PaperRuns) -> list[dict[str, Any]]:
    """Prediction MAE |nu_hat - nu_true| (evaluation phase), all and split by packs."""
    rows = []
    for rule, label, n_train in rep.cells():
        group = rep.group(label, n_train, rule)
        s = stat(r.mae for r in group)
        rows.append(
            {
                "tie_break": rule,
                "variant": label,
                "n_train": n_train,
                "mae_mean": s.mean,
                "mae_std": s.std,
                "packed_share": stat(r.packed_share for r in group).mean,
                "mae_packed": stat(r.mae_packed for r in group).mean,
                "mae_unpacked": stat(r.mae_unpacked for r in group).mean,
                "runs": s.total,
            }
        )
    return rows


def write_report(out_dir: str | Path) -> Path:
    """Write figures, ``steps_to.csv``, ``prediction_mae.csv`` and ``report.md``; returns it."""
    rep = PaperRuns(out_dir)
    figs = write_figures(rep)
    mae = mae_table(rep)
    write_csv(rep.out / "steps_to.csv", STEPS_COLUMNS, steps_table(rep))
    write_csv(rep.out / "prediction_mae.csv", MAE_COLUMNS, mae)
    lines = [*_introduction(rep), "## Verdicts", "", *[f"{v}\n" for v in verdicts(rep)],
             *_steps_section(rep), *_mae_section(mae), "", *failed_section(rep.table)]
    lines += ["## Figures", ""] + [f"![{f}]({f})" for f in figs] + [""]
    path = rep.out / "report.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path


def _introduction(rep: PaperRuns) -> list[str]:
    """Open the report: its title, what was run, the runs by status, groups without spread."""
    seeds = sorted({r.seed for r in rep.main})
    per_rule = ", ".join(f"{r} {rep.lengths[r]}" for r in rep.rules if rep.lengths[r])
    lines = [
        "# Paper experiment (Yang, Minai and Polycarpou 2007, Sec. 8): what holds here",
        "",
        f"{len(rep.runs)} runs: {rep.team} UAVs ({len(seeds)} seeds per point), tie-break "
        f"rules and training lengths: {per_rule}; {len(rep.paths)} path runs. Ties of equal "
        "reward are broken at random (seeded) or by the fixed order l, f, r (`first`). Steps "
        "are evaluation steps on a fresh map with learning off (greedy: no training). Spread "
        "is the standard deviation over seeds; censored runs (98 % not reached) count as "
        "n_eval + 1 steps in the comparisons.",
        "",
        status_line(tabled_status(r) for r in rep.table),
        "",
    ]
    same = identical_over_seeds(rep)
    if same:
        lines += [
            "Identical over seeds (nothing random in them: fixed starts, no learning and a "
            "fixed tie-break order, so their seeds are one run and their spread is 0): "
            + ", ".join(same)
            + ".",
            "",
        ]
    return lines


def _steps_section(rep: PaperRuns) -> list[str]:
    """Tabulate steps to each level per rule, variant and training length (markdown)."""
    head = ["tie-break", "variant", "n_train", *(f"{p} %" for p in CERTAINTY_LEVELS)]
    rows = [[rule, label, n_train,
             *(stat(r.steps_to[p] for r in rep.group(label, n_train, rule)).text()
               for p in CERTAINTY_LEVELS)]
            for rule, label, n_train in rep.cells()]
    return ["## Steps to 50 / 75 / 90 / 98 % (mean ± sd over runs that reached it)", "",
            markdown_table(head, rows)]


def _mae_section(mae: list[dict[str, Any]]) -> list[str]:
    """Tabulate the prediction error (:func:`mae_table`), saying what its columns mean."""
    head = ["tie-break", "variant", "n_train", "MAE", "share in packs", "MAE in packs",
            "MAE elsewhere"]
    rows = [[row["tie_break"], row["variant"], row["n_train"],
             f"{row['mae_mean']:.3f} ± {row['mae_std']:.3f}", pct(row["packed_share"]),
             _mae_cell(row["mae_packed"]), _mae_cell(row["mae_unpacked"])] for row in mae]
    return [
        "",
        "## Prediction error |ν̂ - ν| over the evaluation phase (allowed candidates, live UAVs)",
        "",
        "Greedy uses no prediction; its row is the error of assuming ν = 1 (alone). *In packs*: "
        "predictions made by a UAV that shares its cell and heading at t+1 with another; such "
        "UAVs have identical states, so a shared predictor (CL) gives them identical rewards and "
        "they move together, and the occupancy of the cell they pick is the pack size "
        '(`planner.learning`, "Why CL predicts worse"). Share and split MAE are means over '
        "runs.",
        "",
        markdown_table(head, rows),
    ]


def _mae_cell(value: float) -> str:
    """Render a mean prediction error to 3 decimals ("n/a" for nan)."""
    return "n/a" if math.isnan(value) else f"{value:.3f}"
