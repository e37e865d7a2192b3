"""The paper experiment's runs, read from its ``runs.csv`` and grouped for the report.

Every run is grouped by its tie-break rule (``strategy.tie_break``: "random" or "first");
*curves* (Figs. 5, 7) are runs of the largest team in the experiment, keyed by variant and
training length; greedy has no training (``n_train = 0``) and is drawn on every panel;
*paths* (Figs. 8, 9) are the variants whose name starts with :data:`PATHS_PREFIX` (smaller
teams). Failed runs (``runs.csv`` status ``"failed"``) are left out: they have no figures.
"""

from __future__ import annotations

import csv
import json
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from bridge.studies.run_table import number, read_table, tabled_status
from bridge.studies.status import FAILED
from planner.certainty import CERTAINTY_LEVELS
from planner.strategies import TIE_BREAKS

PATHS_PREFIX = "paths-"
"""Variant names starting with it are the path runs (Figs. 8-9)."""
MAE_COLUMN = "prediction_mae"
"""The ``runs.csv`` column of a run's prediction error."""


@dataclass(frozen=True)
class Run:
    """One finished run as the report needs it (``tie_break`` "random" or "first")."""

    run_id: str
    variant: str
    mode: str
    pi: float | None
    tie_break: str
    n_train: int
    n_vehicles: int
    seed: int
    steps_to: dict[int, int | None]
    n_eval: int
    mae: float | None
    packed_share: float | None
    mae_packed: float | None
    mae_unpacked: float | None
    overlap_50: float | None



def read_runs(out_dir: Path) -> list[Run]:
    """Read ``runs.csv`` into :class:`Run` records, failed runs left out (they have no figures)."""
    runs = []
    for row in read_table(out_dir):
        if tabled_status(row) == FAILED:
            continue
        steps: dict[int, int | None] = {}
        for p in CERTAINTY_LEVELS:
            v = number(row.get(f"steps_to_{p}"))
            steps[p] = None if v is None else int(v)
        pi = number(row.get("pi"))
        runs.append(
            Run(
                run_id=row["run_id"],
                variant=row["variant"],
                mode=row["mode"],
                pi=pi,
                tie_break=row.get("tie_break") or "random",
                n_train=int(float(row["n_train"] or 0)),
                n_vehicles=int(row["n_vehicles"]),
                seed=int(row["seed"]),
                steps_to=steps,
                n_eval=int(float(row["n_eval"])),
                mae=number(row.get(MAE_COLUMN)),
                packed_share=number(row.get("packed_share")),
                mae_packed=number(row.get("mae_packed")),
                mae_unpacked=number(row.get("mae_unpacked")),
                overlap_50=number(row.get("overlap_50")),
            )
        )
    return runs


def read_curves(out_dir: Path) -> dict[str, NDArray[np.float64]]:
    """Certainty per step of every run (index = step) from ``certainty.csv``."""
    points: dict[str, list[tuple[int, float]]] = defaultdict(list)
    with (out_dir / "certainty.csv").open(encoding="utf-8") as f:
        for row in csv.DictReader(f):
            points[row["run_id"]].append((int(row["step"]), float(row["certainty"])))
    curves = {}
    for run_id, pts in points.items():
        pts.sort()
        curves[run_id] = np.array([c for _, c in pts])
    return curves



def variant_label(run: Run) -> str:
    """Name the legend label of a variant: greedy, CL, DL, OCL pi=..."""
    if run.mode == "ocl":
        return f"OCL π={run.pi:g}"
    return run.mode.upper() if run.mode in ("cl", "dl") else run.mode


def steps_of(runs: Iterable[Run], level: int, *, penalise: bool = False) -> list[float]:
    """List steps to ``level`` %; censored runs dropped, or ``n_eval + 1`` if penalised."""
    out = []
    for r in runs:
        v = r.steps_to[level]
        if v is not None:
            out.append(float(v))
        elif penalise:
            out.append(float(r.n_eval + 1))
    return out



class PaperRuns:
    """The paper experiment's output folder, grouped by tie-break rule, variant and length."""

    def __init__(self, out_dir: str | Path) -> None:
        self.out = Path(out_dir)
        self.table = read_table(self.out)
        self.runs = read_runs(self.out)
        self.curves = read_curves(self.out)
        main = [r for r in self.runs if not r.variant.startswith(PATHS_PREFIX)]
        self.team = max((r.n_vehicles for r in main), default=0)
        self.main = [r for r in main if r.n_vehicles == self.team]
        self.paths = [r for r in self.runs if r.variant.startswith(PATHS_PREFIX)]
        present = {r.tie_break for r in self.runs}
        self.rules = [t for t in TIE_BREAKS if t in present] + sorted(present - set(TIE_BREAKS))
        self.lengths = {
            rule: sorted(
                {r.n_train for r in self.main if r.mode != "greedy" and r.tie_break == rule}
            )
            for rule in self.rules
        }
        self.train_lengths = sorted({n for v in self.lengths.values() for n in v})
        labels: dict[str, Run] = {}
        for r in self.main:
            labels.setdefault(variant_label(r), r)
        order = {"greedy": 0, "CL": 1, "DL": 2}
        self.labels = sorted(labels, key=lambda k: (order.get(k, 3), labels[k].pi or 0.0))

    def group(self, label: str, n_train: int | None = None, rule: str = "random") -> list[Run]:
        """Select the main runs of one variant label, tie-break rule and length (greedy: any)."""
        return [
            r
            for r in self.main
            if variant_label(r) == label
            and r.tie_break == rule
            and (r.mode == "greedy" or n_train is None or r.n_train == n_train)
        ]

    def cells(self) -> list[tuple[str, str, int]]:
        """Every (rule, label, n_train) with runs, in table order (greedy: n_train 0)."""
        out = []
        for rule in self.rules:
            for label in self.labels:
                for n_train in [0] if label == "greedy" else self.lengths[rule]:
                    if self.group(label, n_train, rule):
                        out.append((rule, label, n_train))
        return out


    def overlap_curves(self) -> dict[tuple[str, str], NDArray[np.float64]]:
        """Cumulative share of repeat scans vs step, ``(seeds, steps)`` per (rule, path kind).

        The path kind is the variant name without the ``paths-`` prefix and the rule suffix.
        """
        out: dict[tuple[str, str], list[NDArray[np.float64]]] = defaultdict(list)
        for r in self.paths:
            scans, repeats = [], []
            with (self.out / "runs" / r.run_id / "eval.csv").open(encoding="utf-8") as f:
                for row in csv.DictReader(f):
                    scans.append(float(row["scans"]))
                    repeats.append(float(row["repeat_scans"]))
            cs = np.cumsum(scans)
            share = np.divide(np.cumsum(repeats), cs, out=np.zeros_like(cs), where=cs > 0)
            out[(r.tie_break, path_kind(r))].append(share)
        result = {}
        for k, v in out.items():
            n = min(len(a) for a in v)
            result[k] = np.stack([a[:n] for a in v])
        return result


    def grid_sizes(self) -> str:
        """Name the main runs' areas, ``"lx x ly"``, from their summaries ("" when none is read)."""
        sizes: set[tuple[int, int]] = set()
        for run in self.main:
            path = self.out / "runs" / run.run_id / "summary.json"
            try:
                summary = json.loads(path.read_text(encoding="utf-8"))
                sizes.add((int(summary["lx"]), int(summary["ly"])))
            except (OSError, ValueError, KeyError, TypeError):
                continue
        return " / ".join(f"{lx} x {ly}" for lx, ly in sorted(sizes))



def path_kind(run: Run) -> str:
    """Name a path variant without ``paths-`` and the ``-<rule>`` suffix: greedy, ocl-0.5."""
    name = run.variant.removeprefix(PATHS_PREFIX)
    return name.removesuffix(f"-{run.tie_break}")


def stack(curves: list[NDArray[np.float64]]) -> NDArray[np.float64] | None:
    """Stack curves cut to the shortest; None when there are none."""
    if not curves:
        return None
    n = min(len(c) for c in curves)
    return np.stack([c[:n] for c in curves])




def identical_over_seeds(rep: PaperRuns) -> list[str]:
    """Name the groups whose runs are identical over seeds (nothing random in them)."""
    groups: dict[str, list[Run]] = {}
    for rule, label, n_train in rep.cells():
        groups[f"{label} ({rule}, n_train {n_train})"] = rep.group(label, n_train, rule)
    for r in rep.paths:
        groups.setdefault(f"paths {path_kind(r)} ({r.tie_break})", []).append(r)
    out = []
    for name, runs in groups.items():
        keys = {(tuple(r.steps_to.items()), r.overlap_50, r.mae) for r in runs}
        if len(runs) > 1 and len(keys) == 1:
            out.append(name)
    return out


def path_steps(rep: PaperRuns) -> int:
    """Read the number of path steps the path runs were recorded with (default 60)."""
    run = rep.paths[0]
    summary = json.loads((rep.out / "runs" / run.run_id / "summary.json").read_text("utf-8"))
    return int(summary.get("path_steps", 60))
