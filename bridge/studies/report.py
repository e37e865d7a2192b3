"""Figures, tables and ``report.md`` of the paper experiment (Sec. 8, Figs. 5-9), from its output.

Reads what :mod:`bridge.studies.experiment` wrote
 (``runs.csv``, ``certainty.csv``, the run folders) and
writes, into the same folder, PNGs with mean and spread over seeds, CSV tables and
``report.md``, which checks the paper's findings one by one with our numbers. What it groups:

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
the failed ones with their error. Matplotlib is imported lazily with the Agg backend.
"""

from __future__ import annotations

import csv
import json
import math
from collections import Counter, defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bridge.studies.stats import stat, welch_t
from bridge.studies.status import COMPLETE, ERROR_FILE, FAILED
from bridge.studies.tables import markdown_table, write_csv
from planner.certainty import CERTAINTY_LEVELS
from planner.strategies import TIE_BREAKS

PATHS_PREFIX = "paths-"
MAE_COLUMN = "prediction_mae"
STEPS_COLUMNS = ("tie_break", "variant", "n_train", "level", "mean", "std", "reached", "runs")
"""Columns of ``steps_to.csv``: steps to each level per rule, variant and training length."""
MAE_COLUMNS = ("tie_break", "variant", "n_train", "mae_mean", "mae_std", "packed_share",
               "mae_packed", "mae_unpacked", "runs")
"""Columns of ``prediction_mae.csv``: the prediction error, all and split by packs."""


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


def _num(text: str | None) -> float | None:
    if text is None or text == "" or text == "None":
        return None
    return float(text)


def read_table(out_dir: Path) -> list[dict[str, str]]:
    """Read the rows of ``runs.csv``, every run the experiment recorded (failed ones too)."""
    with (out_dir / "runs.csv").open(encoding="utf-8") as f:
        return list(csv.DictReader(f))


def tabled_status(row: dict[str, str]) -> str:
    """Read a ``runs.csv`` row's status (the column is there only when a run is not complete)."""
    return row.get("status") or COMPLETE


def failed_rows(rows: Iterable[dict[str, str]]) -> list[dict[str, str]]:
    """Select the rows of failed runs: they have no figures and stay out of every statistic."""
    return [r for r in rows if tabled_status(r) == FAILED]


def status_line(statuses: Iterable[str]) -> str:
    """Count the runs by status, saying how many failed ones the figures leave out."""
    counts = Counter(statuses)
    text = "Runs by status: " + ", ".join(f"{n} {k}" for k, n in sorted(counts.items())) + "."
    if counts[FAILED]:
        text += (f" The {counts[FAILED]} failed run(s) are left out of every table and figure "
                 "(listed with their errors below; a rerun retries them).")
    return text


def failed_section(rows: Iterable[dict[str, str]]) -> list[str]:
    """Markdown list of the failed runs with their error and traceback file (none: no lines)."""
    failed = failed_rows(rows)
    if not failed:
        return []
    return ["## Failed runs (left out of the statistics)", "", *(
        f"- `{r['run_id']}`: {r.get('reason')} (traceback: runs/{r['run_id']}/{ERROR_FILE})"
        for r in failed), ""]


def read_runs(out_dir: Path) -> list[Run]:
    """Read ``runs.csv`` into :class:`Run` records, failed runs left out (they have no figures)."""
    runs = []
    for row in read_table(out_dir):
        if tabled_status(row) == FAILED:
            continue
        steps: dict[int, int | None] = {}
        for p in CERTAINTY_LEVELS:
            v = _num(row.get(f"steps_to_{p}"))
            steps[p] = None if v is None else int(v)
        pi = _num(row.get("pi"))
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
                mae=_num(row.get(MAE_COLUMN)),
                packed_share=_num(row.get("packed_share")),
                mae_packed=_num(row.get("mae_packed")),
                mae_unpacked=_num(row.get("mae_unpacked")),
                overlap_50=_num(row.get("overlap_50")),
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


def _label(run: Run) -> str:
    """Legend label of a variant: greedy, CL, DL, OCL pi=..."""
    if run.mode == "ocl":
        return f"OCL π={run.pi:g}"
    return run.mode.upper() if run.mode in ("cl", "dl") else run.mode


def _steps(runs: Iterable[Run], level: int, *, penalise: bool = False) -> list[float]:
    """List steps to ``level`` %; censored runs dropped, or ``n_eval + 1`` if penalised."""
    out = []
    for r in runs:
        v = r.steps_to[level]
        if v is not None:
            out.append(float(v))
        elif penalise:
            out.append(float(r.n_eval + 1))
    return out


class Report:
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
            labels.setdefault(_label(r), r)
        order = {"greedy": 0, "CL": 1, "DL": 2}
        self.labels = sorted(labels, key=lambda k: (order.get(k, 3), labels[k].pi or 0.0))

    def group(self, label: str, n_train: int | None = None, rule: str = "random") -> list[Run]:
        """Select the main runs of one variant label, tie-break rule and length (greedy: any)."""
        return [
            r
            for r in self.main
            if _label(r) == label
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

    # ----- tables ------------------------------------------------------------------------

    def steps_table(self) -> list[dict[str, Any]]:
        """Tabulate steps to 50/75/90/98 % per rule, variant and training length."""
        rows = []
        for rule, label, n_train in self.cells():
            group = self.group(label, n_train, rule)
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

    def mae_table(self) -> list[dict[str, Any]]:
        """Prediction MAE |nu_hat - nu_true| (evaluation phase), all and split by packs."""
        rows = []
        for rule, label, n_train in self.cells():
            group = self.group(label, n_train, rule)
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
            out[(r.tie_break, _path_kind(r))].append(share)
        result = {}
        for k, v in out.items():
            n = min(len(a) for a in v)
            result[k] = np.stack([a[:n] for a in v])
        return result

    # ----- figures -----------------------------------------------------------------------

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

    def figures(self) -> list[str]:
        """Write the PNGs; returns their file names."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        names = []
        colours = {label: f"C{i}" for i, label in enumerate(self.labels)}
        rules = [r for r in self.rules if self.lengths[r]]
        if self.main and rules:
            grid = self.grid_sizes()
            where = f"{self.team} UAVs, {grid}" if grid else f"{self.team} UAVs"
            for zoom in (False, True):
                fig, axes = plt.subplots(
                    1, len(rules), figsize=(6.5 * len(rules), 4.5), sharey=True, squeeze=False
                )
                for ax, rule in zip(axes[0], rules, strict=True):
                    longest = self.lengths[rule][-1]
                    for label in self.labels:
                        group = self.group(label, longest, rule)
                        arr = _stack(
                            [self.curves[r.run_id] for r in group if r.run_id in self.curves]
                        )
                        if arr is None:
                            continue
                        steps = np.arange(arr.shape[1])
                        mean, sd = arr.mean(0), arr.std(0)
                        ax.plot(steps, 100 * mean, color=colours[label], label=label)
                        if not zoom:
                            ax.fill_between(
                                steps,
                                100 * (mean - sd),
                                100 * (mean + sd),
                                color=colours[label],
                                alpha=0.15,
                            )
                    if zoom:
                        ax.set_xlim(0, 60)
                    else:
                        ax.axhline(98, color="grey", lw=0.8, ls=":")
                    ax.set_xlabel("evaluation step")
                    ax.set_title(f"tie-break {rule}, after {longest} training steps")
                    ax.legend(fontsize=8)
                axes[0][0].set_ylabel("certainty 1 - Z/Z0 (%)")
                what = "first 60 steps, mean" if zoom else "mean ± sd"
                fig.suptitle(f"{where} ({what} over seeds)")
                name = "fig5_certainty_zoom.png" if zoom else "fig5_certainty.png"
                names.append(_save(fig, self.out / name))

            fig, ax = plt.subplots(figsize=(9, 4.5))
            styles = {"random": ("-", "o"), "first": ("--", "s")}
            for rule in rules:
                ls, marker = styles.get(rule, (":", "^"))
                for label in self.labels:
                    if label == "greedy":
                        group = self.group(label, rule=rule)
                        if group:
                            s = stat(_steps(group, 98, penalise=True))
                            ax.axhline(
                                s.mean,
                                color=colours[label],
                                ls=ls,
                                lw=1,
                                label=f"greedy ({rule})",
                            )
                        continue
                    pts = [
                        (n, stat(_steps(self.group(label, n, rule), 98, penalise=True)))
                        for n in self.lengths[rule]
                    ]
                    ax.errorbar(
                        [n for n, _ in pts],
                        [s.mean for _, s in pts],
                        yerr=[s.std for _, s in pts],
                        marker=marker,
                        ls=ls,
                        capsize=3,
                        color=colours[label],
                        mfc="none" if rule != "random" else colours[label],
                        label=f"{label} ({rule})",
                    )
            ax.set_xlabel("training steps n_train")
            ax.set_ylabel("steps to 98 % certainty")
            ax.set_title("Fig. 7 style: steps to 98 % vs training length (mean ± sd)")
            ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
            names.append(_save(fig, self.out / "fig7_steps98_vs_training.png"))

            panels = [(rule, n) for rule in rules for n in self.lengths[rule]]
            fig, axes = plt.subplots(
                1, len(panels), figsize=(3.2 * len(panels), 4.5), sharey=True, squeeze=False
            )
            for i, (ax, (rule, n_train)) in enumerate(zip(axes[0], panels, strict=True)):
                bottom = np.zeros(len(self.labels))
                prev = np.zeros(len(self.labels))
                for j, p in enumerate(CERTAINTY_LEVELS):
                    vals = np.array(
                        [
                            stat(_steps(self.group(lb, n_train, rule), p, penalise=True)).mean
                            for lb in self.labels
                        ]
                    )
                    inc = vals - prev
                    ax.bar(
                        range(len(self.labels)),
                        inc,
                        bottom=bottom,
                        color=f"C{j}",
                        label=f"{p} %" if i == 0 else None,
                    )
                    bottom = bottom + inc
                    prev = vals
                ax.set_xticks(range(len(self.labels)), self.labels, rotation=60, fontsize=7)
                ax.set_title(f"{rule}, n_train = {n_train}", fontsize=9)
            axes[0][0].set_ylabel("steps to 50 / 75 / 90 / 98 %")
            fig.legend(loc="upper right", fontsize=8)
            names.append(_save(fig, self.out / "fig6_steps_levels.png"))
        if self.paths:
            names.extend(self._path_figures(plt))
        return names

    def _path_figures(self, plt: Any) -> list[str]:
        """Figs. 8-9 style paths (seed 0 of each rule and kind) and the overlap curves."""
        names = []
        rules = [r for r in self.rules if any(p.tie_break == r for p in self.paths)]
        kinds = sorted({_path_kind(r) for r in self.paths}, key=lambda k: (k != "greedy", k))
        fig, axes = plt.subplots(
            len(rules),
            len(kinds),
            figsize=(5 * len(kinds), 5 * len(rules)),
            squeeze=False,
        )
        steps_shown = _path_steps(self)
        for row, rule in enumerate(rules):
            for col, kind in enumerate(kinds):
                ax = axes[row][col]
                runs = [r for r in self.paths if r.tie_break == rule and _path_kind(r) == kind]
                if not runs:
                    ax.set_axis_off()
                    continue
                run = min(runs, key=lambda r: r.seed)
                folder = self.out / "runs" / run.run_id
                resolved = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
                tracks: dict[int, list[tuple[int, int]]] = defaultdict(list)
                with (folder / "paths.csv").open(encoding="utf-8") as f:
                    for rec in csv.DictReader(f):
                        if int(rec["step"]) <= steps_shown:
                            tracks[int(rec["vehicle_id"])].append((int(rec["x"]), int(rec["y"])))
                for vid, pts in sorted(tracks.items()):
                    a = np.array(pts)
                    ax.plot(a[:, 0], a[:, 1], marker=".", ms=3, lw=1, label=f"UAV {vid}")
                    ax.plot(a[0, 0], a[0, 1], "ks", ms=4)
                lx = resolved.get("lx", 20)
                ly = resolved.get("ly", 20)
                ax.add_patch(plt.Rectangle((-0.5, -0.5), lx, ly, fill=False, ec="grey"))
                ax.set_aspect("equal")
                ax.set_title(f"{kind}, tie-break {rule} (seed {run.seed}), steps 0-{steps_shown}")
                ax.legend(fontsize=6, loc="upper right")
        names.append(_save(fig, self.out / "fig8_9_paths.png"))
        fig, ax = plt.subplots(figsize=(7, 4.5))
        colour = {k: f"C{i}" for i, k in enumerate(kinds)}
        for (rule, kind), arr in sorted(self.overlap_curves().items()):
            steps = np.arange(arr.shape[1])
            mean, sd = arr.mean(0), arr.std(0)
            ls = "-" if rule == "random" else "--"
            ax.plot(steps, 100 * mean, color=colour[kind], ls=ls, label=f"{kind} ({rule})")
            ax.fill_between(
                steps, 100 * (mean - sd), 100 * (mean + sd), color=colour[kind], alpha=0.1
            )
        ax.set_xlim(0, max(steps_shown, 1) * 2)
        ax.set_xlabel("evaluation step")
        ax.set_ylabel("repeat scans so far (% of scans)")
        ax.set_title("path overlap: share of scans on already-scanned cells (mean ± sd)")
        ax.legend(fontsize=8)
        names.append(_save(fig, self.out / "fig9_overlap.png"))
        return names


def _path_kind(run: Run) -> str:
    """Name a path variant without ``paths-`` and the ``-<rule>`` suffix: greedy, ocl-0.5."""
    name = run.variant.removeprefix(PATHS_PREFIX)
    return name.removesuffix(f"-{run.tie_break}")


def _stack(curves: list[NDArray[np.float64]]) -> NDArray[np.float64] | None:
    """Stack curves cut to the shortest; None when there are none."""
    if not curves:
        return None
    n = min(len(c) for c in curves)
    return np.stack([c[:n] for c in curves])


def _save(fig: Any, path: Path) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path.name


def _fmt_t(t: float) -> str:
    return "n/a" if math.isnan(t) else f"{t:.1f}"


def _verdict(ok: Sequence[bool]) -> str:
    if not ok:
        return "**not tested** (no runs the rule applies to)"
    if all(ok):
        return "**holds**"
    if any(ok):
        return "**holds in part**"
    return "**does not hold**"


Claim = tuple[list[bool], str]
"""Per rule: the checks of one claim (True = holds) and the numbers behind them."""


def _mean(values: Sequence[float]) -> float:
    return float(np.mean(values)) if len(values) else math.nan


def _claim_98(rep: Report, rule: str) -> Claim:
    """Claim 1: 98 % in under 200 steps, every cooperative variant at the longest training."""
    longest = rep.lengths[rule][-1]
    lines, ok = [], []
    for lb in rep.labels:
        if lb == "greedy":
            continue
        group = rep.group(lb, longest, rule)
        if not group:
            continue
        s = stat(r.steps_to[98] for r in group)
        worst = max(_steps(group, 98, penalise=True), default=math.nan)
        ok.append(s.reached == s.total and s.total > 0 and s.mean < 200)
        lines.append(f"{lb} {s.text()} (slowest {worst:.0f})")
    g = stat(r.steps_to[98] for r in rep.group("greedy", rule=rule))
    return ok, f"n_train {longest}: " + "; ".join(lines) + f"; greedy {g.text()}"


def _claim_greedy(rep: Report, rule: str) -> Claim:
    """Claim 2: greedy much worse (>= 10 % more steps to 98 %, Welch t > 2) than each mode."""
    longest = rep.lengths[rule][-1]
    greedy = _steps(rep.group("greedy", rule=rule), 98, penalise=True)
    gm = _mean(greedy)
    lines, ok = [], []
    for lb in rep.labels:
        c = _steps(rep.group(lb, longest, rule), 98, penalise=True)
        if lb == "greedy" or not c:
            continue
        cm = _mean(c)
        t = welch_t(greedy, c)
        rel = (gm - cm) / cm if cm else math.nan
        ok.append(bool(rel >= 0.10 and t > 2))
        lines.append(f"{lb} {cm:.1f} (greedy {100 * rel:+.0f} %, t = {_fmt_t(t)})")
    return ok, f"greedy {gm:.1f} steps vs " + "; ".join(lines)


def _claim_ocl(rep: Report, rule: str) -> Claim:
    """Claim 3: OCL within 5 % of CL's steps to 98 % at n_train >= 50."""
    ocls = [lb for lb in rep.labels if lb.startswith("OCL") and not lb.endswith("π=0")]
    lines, ok = [], []
    faster = True
    for n_train in rep.lengths[rule]:
        cl = _steps(rep.group("CL", n_train, rule), 98, penalise=True)
        present = [lb for lb in ocls if rep.group(lb, n_train, rule)]
        if not cl or not present:
            continue
        clm = _mean(cl)
        parts = []
        for lb in present:
            om = _mean(_steps(rep.group(lb, n_train, rule), 98, penalise=True))
            rel = (om - clm) / clm if clm else math.nan
            if n_train >= 50:
                ok.append(bool(abs(rel) <= 0.05))
            faster = faster and om < clm
            parts.append(f"{lb} {om:.1f} ({100 * rel:+.1f} %)")
        lines.append(f"n_train {n_train}: CL {clm:.1f}, " + ", ".join(parts))
    text = "; ".join(lines)
    if lines and faster:
        text += (
            " — every OCL variant is faster than CL at every training length, so the "
            "premise (CL best, OCL catching up with training) does not hold"
        )
    return ok, text


def _claim_dl(rep: Report, rule: str) -> Claim:
    """Claim 4: DL slower than CL and OCL π=0.5 (Welch t > 2) at every training length."""
    ocls = [lb for lb in rep.labels if lb.startswith("OCL")]
    ref = "OCL π=0.5" if "OCL π=0.5" in ocls else (ocls[0] if ocls else None)
    lines, ok = [], []
    for n_train in rep.lengths[rule]:
        dl = _steps(rep.group("DL", n_train, rule), 98, penalise=True)
        cl = _steps(rep.group("CL", n_train, rule), 98, penalise=True)
        if not dl or not cl:
            continue
        t_cl = welch_t(dl, cl)
        part = f"n_train {n_train}: DL {_mean(dl):.1f} vs CL {_mean(cl):.1f} (t = {_fmt_t(t_cl)})"
        good = t_cl > 2
        o = [] if ref is None else _steps(rep.group(ref, n_train, rule), 98, penalise=True)
        if o:
            t_o = welch_t(dl, o)
            part += f", {ref} {_mean(o):.1f} (t = {_fmt_t(t_o)})"
            good = good and t_o > 2
        ok.append(bool(good))
        lines.append(part)
    return ok, "; ".join(lines)


def _claim_overlap(rep: Report, rule: str) -> Claim:
    """Claim 5: greedy path runs repeat more scans than the cooperative ones (Welch t > 2)."""
    curves = {k: v for (r, k), v in rep.overlap_curves().items() if r == rule}
    steps = _path_steps(rep)
    lines, ok = [], []
    for gk in (k for k in curves if "greedy" in k):
        gv = curves[gk][:, min(steps, curves[gk].shape[1] - 1)]
        for other in (k for k in curves if "greedy" not in k):
            ov = curves[other][:, min(steps, curves[other].shape[1] - 1)]
            t = welch_t(gv, ov)
            ok.append(bool(t > 2))
            lines.append(
                f"{gk} {100 * gv.mean():.1f} ± {100 * gv.std(ddof=1):.1f} % vs {other} "
                f"{100 * ov.mean():.1f} ± {100 * ov.std(ddof=1):.1f} % (t = {_fmt_t(t)})"
            )
    packs = defaultdict(list)
    for r in rep.paths:
        if r.tie_break == rule and r.packed_share is not None:
            packs[_path_kind(r)].append(r.packed_share)
    if packs:
        lines.append(
            "over the whole evaluation, predictions made in packs (UAVs sharing cell and heading, "
            "i.e. following one another): "
            + ", ".join(f"{k} {_pct(_mean(v))}" for k, v in sorted(packs.items()))
        )
    return ok, "; ".join(lines)


CLAIMS = (
    (
        "Cooperative search reaches 98 % certainty in under 200 steps",
        "every cooperative variant at the longest training, all runs, mean < 200",
        _claim_98,
    ),
    (
        "Greedy performs much worse than the cooperative modes",
        "greedy's mean steps to 98 % at least 10 % above each cooperative variant's, Welch t > 2",
        _claim_greedy,
    ),
    (
        "OCL (π > 0) is close to CL after about 50 training steps",
        "mean steps to 98 % within 5 % of CL's at n_train >= 50",
        _claim_ocl,
    ),
    (
        "DL is consistently worse than both CL and OCL",
        "DL's steps to 98 % above CL's and OCL π=0.5's with Welch t > 2 at every length",
        _claim_dl,
    ),
)


def verdicts(rep: Report) -> list[str]:
    """Check the claims of Sec. 8 as markdown items, each with a verdict per tie-break rule."""
    rules = [r for r in rep.rules if rep.lengths[r]]
    if not rules:
        return ["No learned runs in this experiment: nothing to check."]
    out: list[str] = []
    claims: list[tuple[str, str, dict[str, Claim]]] = [
        (title, rule_text, {r: check(rep, r) for r in rules}) for title, rule_text, check in CLAIMS
    ]
    path_rules = [r for r in rep.rules if any(p.tie_break == r for p in rep.paths)]
    if path_rules:
        n_paths = rep.paths[0].n_vehicles
        claims.append(
            (
                "Greedy paths overlap more (they follow each other)",
                f"share of scans on already-scanned cells over the first {_path_steps(rep)} "
                f"steps, {n_paths} UAVs, Welch t > 2",
                {r: _claim_overlap(rep, r) for r in path_rules},
            )
        )
    for i, (title, rule_text, per_rule) in enumerate(claims, start=1):
        head = "; ".join(f"{r}: {_verdict(ok)}" for r, (ok, _) in per_rule.items())
        body = [
            f"   - tie-break {r}: {text or 'no runs to compare'}."
            for r, (_, text) in per_rule.items()
        ]
        out.append(f"{i}. *{title}* — {head} (rule: {rule_text}).\n" + "\n".join(body))
    for rule in rules:
        longest = rep.lengths[rule][-1]
        groups = {lb: rep.group(lb, longest, rule) for lb in rep.labels}
        groups = {lb: g for lb, g in groups.items() if g}
        overlap = {lb: stat(r.overlap_50 for r in g) for lb, g in groups.items()}
        packs = {lb: stat(r.packed_share for r in g) for lb, g in groups.items()}
        out.append(
            f"Overlap in the {rep.team}-UAV runs, tie-break {rule}, n_train {longest} (share of "
            "repeat scans until 50 % certainty): "
            + "; ".join(
                f"{lb} {100 * s.mean:.1f} ± {100 * s.std:.1f} %" for lb, s in overlap.items()
            )
            + ". Share of predictions made by UAVs in packs (sharing cell and heading with "
            "another, i.e. following it): "
            + "; ".join(f"{lb} {_pct(s.mean)}" for lb, s in packs.items())
            + "."
        )
    return out


def identical_over_seeds(rep: Report) -> list[str]:
    """Name the groups whose runs are identical over seeds (nothing random in them)."""
    groups: dict[str, list[Run]] = {}
    for rule, label, n_train in rep.cells():
        groups[f"{label} ({rule}, n_train {n_train})"] = rep.group(label, n_train, rule)
    for r in rep.paths:
        groups.setdefault(f"paths {_path_kind(r)} ({r.tie_break})", []).append(r)
    out = []
    for name, runs in groups.items():
        keys = {(tuple(r.steps_to.items()), r.overlap_50, r.mae) for r in runs}
        if len(runs) > 1 and len(keys) == 1:
            out.append(name)
    return out


def _path_steps(rep: Report) -> int:
    """Read the number of path steps the path runs were recorded with (default 60)."""
    run = rep.paths[0]
    summary = json.loads((rep.out / "runs" / run.run_id / "summary.json").read_text("utf-8"))
    return int(summary.get("path_steps", 60))


def _pct(value: float) -> str:
    return "n/a" if math.isnan(value) else f"{100 * value:.0f} %"


def _mae_cell(value: float) -> str:
    return "n/a" if math.isnan(value) else f"{value:.3f}"


def write_report(out_dir: str | Path) -> Path:
    """Write figures, ``steps_to.csv``, ``prediction_mae.csv`` and ``report.md``; returns it."""
    rep = Report(out_dir)
    figs = rep.figures()
    steps = rep.steps_table()
    mae = rep.mae_table()
    write_csv(rep.out / "steps_to.csv", STEPS_COLUMNS, steps)
    write_csv(rep.out / "prediction_mae.csv", MAE_COLUMNS, mae)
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
    lines += [
        "## Verdicts",
        "",
        *[f"{v}\n" for v in verdicts(rep)],
        "## Steps to 50 / 75 / 90 / 98 % (mean ± sd over runs that reached it)",
        "",
        markdown_table(["tie-break", "variant", "n_train", *(f"{p} %" for p in CERTAINTY_LEVELS)],
                       [[rule, label, n_train,
                         *(stat(r.steps_to[p] for r in rep.group(label, n_train, rule)).text()
                           for p in CERTAINTY_LEVELS)]
                        for rule, label, n_train in rep.cells()]),
    ]
    lines += [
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
        markdown_table(
            ["tie-break", "variant", "n_train", "MAE", "share in packs", "MAE in packs",
             "MAE elsewhere"],
            [[row["tie_break"], row["variant"], row["n_train"],
              f"{row['mae_mean']:.3f} ± {row['mae_std']:.3f}", _pct(row["packed_share"]),
              _mae_cell(row["mae_packed"]), _mae_cell(row["mae_unpacked"])] for row in mae]),
    ]
    lines += ["", *failed_section(rep.table)]
    lines += ["## Figures", ""] + [f"![{f}]({f})" for f in figs] + [""]
    path = rep.out / "report.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path
