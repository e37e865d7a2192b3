"""Figures, tables and ``report.md`` of the paper experiment (Sec. 8, Figs. 5-9), from its output.

Reads what ``bridge.experiment`` wrote (``runs.csv``, ``certainty.csv``, the run folders) and
writes, into the same folder, PNGs with mean and spread over seeds, CSV tables and
``report.md``, which checks the paper's findings one by one with our numbers. What it groups:

- *curves* (Figs. 5, 7) are runs of the largest team in the experiment, keyed by variant and
  training length; greedy has no training (``n_train = 0``) and is drawn on every panel;
- *paths* (Figs. 8, 9) are the variants whose name starts with ``paths-`` (smaller teams).

Steps to X % are censored when a run does not reach X % within its evaluation phase; the
tables give how many runs reached it and average only those (marked ``>`` when some did not).
Comparisons use Welch's t statistic over seeds; the verdict rules are written in the report.
Matplotlib is imported lazily with the Agg backend (no display needed).
"""

from __future__ import annotations

import csv
import json
import math
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bridge.scenario import CERTAINTY_LEVELS

PATHS_PREFIX = "paths-"
MAE_COLUMN = "prediction_mae"


@dataclass(frozen=True)
class Run:
    """One finished run as the report needs it."""

    run_id: str
    variant: str
    mode: str
    pi: float | None
    n_train: int
    n_vehicles: int
    seed: int
    steps_to: dict[int, int | None]
    n_eval: int
    mae: float | None
    overlap_50: float | None


def _num(text: str | None) -> float | None:
    if text is None or text == "" or text == "None":
        return None
    return float(text)


def read_runs(out_dir: Path) -> list[Run]:
    """Read ``runs.csv`` into :class:`Run` records."""
    runs = []
    with (out_dir / "runs.csv").open(encoding="utf-8") as f:
        for row in csv.DictReader(f):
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
                    n_train=int(float(row["n_train"] or 0)),
                    n_vehicles=int(row["n_vehicles"]),
                    seed=int(row["seed"]),
                    steps_to=steps,
                    n_eval=int(float(row["n_eval"])),
                    mae=_num(row.get(MAE_COLUMN)),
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


@dataclass(frozen=True)
class Stat:
    """Mean, standard deviation and count of the runs that reached a level, and of all runs."""

    mean: float
    std: float
    reached: int
    total: int

    @property
    def censored(self) -> bool:
        """Whether some runs never reached the level."""
        return self.reached < self.total

    def text(self, digits: int = 1) -> str:
        """Render as ``mean ± std`` (``>`` and the count when censored)."""
        if self.reached == 0:
            return f"not reached (0/{self.total})"
        s = f"{self.mean:.{digits}f} ± {self.std:.{digits}f}"
        if self.censored:
            s = f"> {s} ({self.reached}/{self.total} reached)"
        return s


def stat(values: Iterable[float | int | None]) -> Stat:
    """Statistics over the values that are not None."""
    vals = list(values)
    got = np.array([v for v in vals if v is not None], dtype=np.float64)
    if got.size == 0:
        return Stat(math.nan, math.nan, 0, len(vals))
    std = float(got.std(ddof=1)) if got.size > 1 else 0.0
    return Stat(float(got.mean()), std, int(got.size), len(vals))


def welch_t(
    a: Sequence[float] | NDArray[np.float64], b: Sequence[float] | NDArray[np.float64]
) -> float:
    """Welch's t statistic of mean(a) - mean(b) (nan with fewer than two values each)."""
    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if x.size < 2 or y.size < 2:
        return math.nan
    se = math.sqrt(x.var(ddof=1) / x.size + y.var(ddof=1) / y.size)
    if se == 0:
        return math.inf if x.mean() != y.mean() else 0.0
    return float((x.mean() - y.mean()) / se)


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
    """The paper experiment's output folder, grouped for figures, tables and verdicts."""

    def __init__(self, out_dir: str | Path) -> None:
        self.out = Path(out_dir)
        self.runs = read_runs(self.out)
        self.curves = read_curves(self.out)
        main = [r for r in self.runs if not r.variant.startswith(PATHS_PREFIX)]
        self.team = max((r.n_vehicles for r in main), default=0)
        self.main = [r for r in main if r.n_vehicles == self.team]
        self.paths = [r for r in self.runs if r.variant.startswith(PATHS_PREFIX)]
        self.train_lengths = sorted({r.n_train for r in self.main if r.mode != "greedy"})
        labels: dict[str, Run] = {}
        for r in self.main:
            labels.setdefault(_label(r), r)
        order = {"greedy": 0, "CL": 1, "DL": 2}
        self.labels = sorted(labels, key=lambda k: (order.get(k, 3), labels[k].pi or 0.0))

    def group(self, label: str, n_train: int | None = None) -> list[Run]:
        """Select the main runs of one variant label at a training length (greedy: any)."""
        return [
            r
            for r in self.main
            if _label(r) == label
            and (r.mode == "greedy" or n_train is None or r.n_train == n_train)
        ]

    # ----- tables ------------------------------------------------------------------------

    def steps_table(self) -> list[dict[str, Any]]:
        """Tabulate steps to 50/75/90/98 % per variant and training length."""
        rows = []
        for label in self.labels:
            lengths = [0] if label == "greedy" else self.train_lengths
            for n_train in lengths:
                group = self.group(label, n_train)
                for p in CERTAINTY_LEVELS:
                    s = stat(r.steps_to[p] for r in group)
                    rows.append(
                        {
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
        """Prediction MAE |nu_hat - nu_true| over the evaluation phase per variant and length."""
        rows = []
        for label in self.labels:
            lengths = [0] if label == "greedy" else self.train_lengths
            for n_train in lengths:
                s = stat(r.mae for r in self.group(label, n_train))
                rows.append(
                    {
                        "variant": label,
                        "n_train": n_train,
                        "mae_mean": s.mean,
                        "mae_std": s.std,
                        "runs": s.total,
                    }
                )
        return rows

    def overlap_curves(self) -> dict[str, NDArray[np.float64]]:
        """Cumulative share of repeat scans vs step, ``(seeds, steps)`` per path variant."""
        out: dict[str, list[NDArray[np.float64]]] = defaultdict(list)
        for r in self.paths:
            scans, repeats = [], []
            with (self.out / "runs" / r.run_id / "eval.csv").open(encoding="utf-8") as f:
                for row in csv.DictReader(f):
                    scans.append(float(row["scans"]))
                    repeats.append(float(row["repeat_scans"]))
            cs = np.cumsum(scans)
            share = np.divide(np.cumsum(repeats), cs, out=np.zeros_like(cs), where=cs > 0)
            out[r.variant].append(share)
        result = {}
        for k, v in out.items():
            n = min(len(a) for a in v)
            result[k] = np.stack([a[:n] for a in v])
        return result

    # ----- figures -----------------------------------------------------------------------

    def figures(self) -> list[str]:
        """Write the PNGs; returns their file names."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        names = []
        colours = {label: f"C{i}" for i, label in enumerate(self.labels)}
        if self.main and self.train_lengths:
            longest = self.train_lengths[-1]
            fig, ax = plt.subplots(figsize=(7, 4.5))
            for label in self.labels:
                group = self.group(label, longest)
                arr = _stack([self.curves[r.run_id] for r in group if r.run_id in self.curves])
                if arr is None:
                    continue
                steps = np.arange(arr.shape[1])
                mean, sd = arr.mean(0), arr.std(0)
                ax.plot(steps, 100 * mean, color=colours[label], label=label)
                ax.fill_between(
                    steps, 100 * (mean - sd), 100 * (mean + sd), color=colours[label], alpha=0.15
                )
            ax.axhline(98, color="grey", lw=0.8, ls=":")
            ax.set_xlabel("evaluation step")
            ax.set_ylabel("certainty 1 - Z/Z0 (%)")
            ax.set_title(
                f"{self.team} UAVs, 20 x 20, after {longest} training steps (mean ± sd over seeds)"
            )
            ax.legend(fontsize=8)
            names.append(_save(fig, self.out / "fig5_certainty.png"))
            fig, ax = plt.subplots(figsize=(7, 4.5))
            ax.set_xlim(0, 60)
            for label in self.labels:
                group = self.group(label, longest)
                arr = _stack([self.curves[r.run_id] for r in group if r.run_id in self.curves])
                if arr is not None:
                    ax.plot(100 * arr.mean(0), color=colours[label], label=label)
            ax.set_xlabel("evaluation step")
            ax.set_ylabel("certainty (%)")
            ax.set_title("first 60 steps (mean over seeds)")
            ax.legend(fontsize=8)
            names.append(_save(fig, self.out / "fig5_certainty_zoom.png"))

            fig, ax = plt.subplots(figsize=(7, 4.5))
            for label in self.labels:
                if label == "greedy":
                    s = stat(_steps(self.group(label), 98, penalise=True))
                    ax.axhline(s.mean, color=colours[label], ls="--", label="greedy (no training)")
                    continue
                means, sds = [], []
                for n_train in self.train_lengths:
                    s = stat(_steps(self.group(label, n_train), 98, penalise=True))
                    means.append(s.mean)
                    sds.append(s.std)
                ax.errorbar(
                    self.train_lengths,
                    means,
                    yerr=sds,
                    marker="o",
                    capsize=3,
                    color=colours[label],
                    label=label,
                )
            ax.set_xlabel("training steps n_train")
            ax.set_ylabel("steps to 98 % certainty")
            ax.set_title("Fig. 7 style: steps to 98 % vs training length (mean ± sd)")
            ax.legend(fontsize=8)
            names.append(_save(fig, self.out / "fig7_steps98_vs_training.png"))

            fig, axes = plt.subplots(
                1,
                len(self.train_lengths),
                figsize=(3.2 * len(self.train_lengths), 4.5),
                sharey=True,
                squeeze=False,
            )
            for ax, n_train in zip(axes[0], self.train_lengths, strict=True):
                bottom = np.zeros(len(self.labels))
                prev = np.zeros(len(self.labels))
                for j, p in enumerate(CERTAINTY_LEVELS):
                    vals = np.array(
                        [
                            stat(_steps(self.group(lb, n_train), p, penalise=True)).mean
                            for lb in self.labels
                        ]
                    )
                    inc = vals - prev
                    ax.bar(
                        range(len(self.labels)),
                        inc,
                        bottom=bottom,
                        color=f"C{j}",
                        label=f"{p} %" if n_train == self.train_lengths[0] else None,
                    )
                    bottom = bottom + inc
                    prev = vals
                ax.set_xticks(range(len(self.labels)), self.labels, rotation=60, fontsize=7)
                ax.set_title(f"n_train = {n_train}")
            axes[0][0].set_ylabel("steps to 50 / 75 / 90 / 98 %")
            fig.legend(loc="upper right", fontsize=8)
            names.append(_save(fig, self.out / "fig6_steps_levels.png"))
        if self.paths:
            names.extend(self._path_figures(plt))
        return names

    def _path_figures(self, plt: Any) -> list[str]:
        """Figs. 8-9 style paths (seed 0 of each path variant) and the overlap curves."""
        names = []
        variants = sorted({r.variant for r in self.paths})
        fig, axes = plt.subplots(1, len(variants), figsize=(5 * len(variants), 5), squeeze=False)
        steps_shown = 0
        for ax, variant in zip(axes[0], variants, strict=True):
            run = min((r for r in self.paths if r.variant == variant), key=lambda r: r.seed)
            folder = self.out / "runs" / run.run_id
            resolved = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
            steps_shown = int(resolved.get("path_steps", 60))
            tracks: dict[int, list[tuple[int, int]]] = defaultdict(list)
            with (folder / "paths.csv").open(encoding="utf-8") as f:
                for row in csv.DictReader(f):
                    if int(row["step"]) <= steps_shown:
                        tracks[int(row["vehicle_id"])].append((int(row["x"]), int(row["y"])))
            for vid, pts in sorted(tracks.items()):
                a = np.array(pts)
                ax.plot(a[:, 0], a[:, 1], marker=".", ms=3, lw=1, label=f"UAV {vid}")
                ax.plot(a[0, 0], a[0, 1], "ks", ms=4)
            lx = resolved.get("lx", 20)
            ly = resolved.get("ly", 20)
            ax.add_patch(plt.Rectangle((-0.5, -0.5), lx, ly, fill=False, ec="grey"))
            ax.set_aspect("equal")
            ax.set_title(f"{variant} (seed {run.seed}), steps 0-{steps_shown}")
            ax.legend(fontsize=6, loc="upper right")
        names.append(_save(fig, self.out / "fig8_9_paths.png"))
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for i, (variant, arr) in enumerate(sorted(self.overlap_curves().items())):
            steps = np.arange(arr.shape[1])
            mean, sd = arr.mean(0), arr.std(0)
            ax.plot(steps, 100 * mean, color=f"C{i}", label=variant)
            ax.fill_between(steps, 100 * (mean - sd), 100 * (mean + sd), color=f"C{i}", alpha=0.15)
        ax.set_xlim(0, max(steps_shown, 1) * 2)
        ax.set_xlabel("evaluation step")
        ax.set_ylabel("repeat scans so far (% of scans)")
        ax.set_title("path overlap: share of scans on already-scanned cells (mean ± sd)")
        ax.legend(fontsize=8)
        names.append(_save(fig, self.out / "fig9_overlap.png"))
        return names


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


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    if not rows:
        return
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def _fmt_t(t: float) -> str:
    return "n/a" if math.isnan(t) else f"{t:.1f}"


def _verdict(ok: Sequence[bool]) -> str:
    if not ok:
        return "**not tested** (no runs)"
    if all(ok):
        return "**holds**"
    if any(ok):
        return "**holds in part**"
    return "**does not hold**"


def verdicts(rep: Report) -> list[str]:
    """Check the claims of Sec. 8 as markdown paragraphs."""
    out: list[str] = []
    if not rep.train_lengths:
        return ["No learned runs in this experiment: nothing to check."]
    longest = rep.train_lengths[-1]
    coop = [lb for lb in rep.labels if lb != "greedy"]
    ocls = [lb for lb in coop if lb.startswith("OCL") and not lb.endswith("π=0")]

    def s98(label: str, n_train: int) -> list[float]:
        return _steps(rep.group(label, n_train), 98, penalise=True)

    # 1. 98 % in under 200 steps
    lines, ok = [], []
    for lb in coop:
        group = rep.group(lb, longest)
        s = stat(r.steps_to[98] for r in group)
        worst = max(_steps(group, 98, penalise=True), default=math.nan)
        ok.append(s.reached == s.total and s.total > 0 and s.mean < 200)
        lines.append(f"{lb}: {s.text()} steps (slowest run {worst:.0f})")
    g = stat(r.steps_to[98] for r in rep.group("greedy"))
    out.append(
        f"1. *Cooperative search reaches 98 % certainty in under 200 steps* "
        f"(after {longest} training steps) — {_verdict(ok)}. Mean steps to 98 %: "
        + "; ".join(lines)
        + f". Greedy: {g.text()}."
    )
    # 2. greedy much worse
    greedy = _steps(rep.group("greedy"), 98, penalise=True)
    lines, ok = [], []
    gm = float(np.mean(greedy)) if greedy else math.nan
    for lb in coop:
        c = s98(lb, longest)
        cm = float(np.mean(c)) if c else math.nan
        t = welch_t(greedy, c)
        rel = (gm - cm) / cm if cm else math.nan
        ok.append(bool(rel >= 0.10 and t > 2))
        lines.append(f"{lb} {cm:.1f} (greedy slower by {100 * rel:+.0f} %, t = {_fmt_t(t)})")
    out.append(
        f"2. *Greedy performs much worse than the cooperative modes* — {_verdict(ok)} "
        f"(rule: greedy's mean steps to 98 % at least 10 % above each cooperative mode's, "
        f"Welch t > 2). Greedy {gm:.1f} steps vs " + "; ".join(lines) + "."
    )
    # 3. OCL close to CL after about 50 steps, not before
    lines, ok = [], []
    for n_train in rep.train_lengths:
        cl = s98("CL", n_train)
        clm = float(np.mean(cl)) if cl else math.nan
        parts = []
        for lb in ocls:
            o = s98(lb, n_train)
            om = float(np.mean(o)) if o else math.nan
            rel = (om - clm) / clm if clm else math.nan
            close = abs(rel) <= 0.05
            if n_train >= 50:
                ok.append(bool(close))
            parts.append(f"{lb} {om:.1f} ({100 * rel:+.1f} %)")
        lines.append(f"n_train {n_train}: CL {clm:.1f}, " + ", ".join(parts))
    faster = all(
        np.mean(s98(lb, n)) < np.mean(s98("CL", n)) for lb in ocls for n in rep.train_lengths
    )
    if ocls and faster:
        lines.append(
            "note: every OCL variant is faster than CL at every training length, so the "
            "claim's premise (CL best, OCL catching up with training) does not hold here"
        )
    out.append(
        "3. *OCL (π > 0) is close to CL after about 50 training steps* — "
        f"{_verdict(ok)} (rule: mean steps to 98 % within 5 % of CL's at n_train >= 50). "
        + "; ".join(lines)
        + "."
    )
    # 4. DL worse than both
    lines, ok = [], []
    ref_ocl = "OCL π=0.5" if "OCL π=0.5" in ocls else (ocls[0] if ocls else None)
    for n_train in rep.train_lengths:
        dl = s98("DL", n_train)
        dlm = float(np.mean(dl)) if dl else math.nan
        cl = s98("CL", n_train)
        t_cl = welch_t(dl, cl)
        part = f"n_train {n_train}: DL {dlm:.1f} vs CL {np.mean(cl):.1f} (t = {_fmt_t(t_cl)})"
        good = t_cl > 2
        if ref_ocl is not None:
            o = s98(ref_ocl, n_train)
            t_o = welch_t(dl, o)
            part += f", {ref_ocl} {np.mean(o):.1f} (t = {_fmt_t(t_o)})"
            good = good and t_o > 2
        ok.append(bool(good))
        lines.append(part)
    out.append(
        f"4. *DL is consistently worse than both CL and OCL* — {_verdict(ok)} "
        "(rule: DL's steps to 98 % above CL's and OCL π=0.5's with Welch t > 2 at every "
        "training length). " + "; ".join(lines) + "."
    )
    # 5. greedy paths overlap more
    curves = rep.overlap_curves()
    greedy_keys = [k for k in curves if "greedy" in k]
    other_keys = [k for k in curves if "greedy" not in k]
    if greedy_keys and other_keys and rep.paths:
        path_steps = _path_steps(rep)
        lines, ok = [], []
        for gk in greedy_keys:
            gv = curves[gk][:, min(path_steps, curves[gk].shape[1] - 1)]
            for ok_key in other_keys:
                ov = curves[ok_key][:, min(path_steps, curves[ok_key].shape[1] - 1)]
                t = welch_t(gv, ov)
                ok.append(bool(t > 2))
                lines.append(
                    f"{gk} {100 * gv.mean():.1f} ± {100 * gv.std(ddof=1):.1f} % vs "
                    f"{ok_key} {100 * ov.mean():.1f} ± {100 * ov.std(ddof=1):.1f} % "
                    f"(t = {_fmt_t(t)})"
                )
        n_paths = rep.paths[0].n_vehicles
        out.append(
            f"5. *Greedy paths overlap more (they follow each other)* — {_verdict(ok)} "
            f"(share of scans on already-scanned cells over the first {path_steps} steps, "
            f"{n_paths} UAVs; rule: Welch t > 2). " + "; ".join(lines) + "."
        )
    main_overlap = {lb: stat(r.overlap_50 for r in rep.group(lb, longest)) for lb in rep.labels}
    out.append(
        f"Overlap in the {rep.team}-UAV runs (share of repeat scans until 50 % certainty): "
        + "; ".join(
            f"{lb} {100 * s.mean:.1f} ± {100 * s.std:.1f} %" for lb, s in main_overlap.items()
        )
        + "."
    )
    return out


def _path_steps(rep: Report) -> int:
    """Read the number of path steps the path runs were recorded with (default 60)."""
    run = rep.paths[0]
    summary = json.loads((rep.out / "runs" / run.run_id / "summary.json").read_text("utf-8"))
    return int(summary.get("path_steps", 60))


def write_report(out_dir: str | Path) -> Path:
    """Write figures, ``steps_to.csv``, ``prediction_mae.csv`` and ``report.md``; returns it."""
    rep = Report(out_dir)
    figs = rep.figures()
    steps = rep.steps_table()
    mae = rep.mae_table()
    _write_csv(rep.out / "steps_to.csv", steps)
    _write_csv(rep.out / "prediction_mae.csv", mae)
    seeds = sorted({r.seed for r in rep.main})
    lines = [
        "# Paper experiment (Yang, Minai and Polycarpou 2007, Sec. 8): what holds here",
        "",
        f"{len(rep.runs)} runs: {rep.team} UAVs ({len(seeds)} seeds per point), training "
        f"lengths {rep.train_lengths}; {len(rep.paths)} path runs. Steps are evaluation "
        "steps on a fresh map with learning off (greedy: no training). Spread is the "
        "standard deviation over seeds; censored runs (98 % not reached) count as "
        "n_eval + 1 steps in the comparisons.",
        "",
        "## Verdicts",
        "",
        *[f"{v}\n" for v in verdicts(rep)],
        "## Steps to 50 / 75 / 90 / 98 % (mean ± sd over runs that reached it)",
        "",
        "| variant | n_train | " + " | ".join(f"{p} %" for p in CERTAINTY_LEVELS) + " |",
        "|---|---|" + "---|" * len(CERTAINTY_LEVELS),
    ]
    for label in rep.labels:
        for n_train in [0] if label == "greedy" else rep.train_lengths:
            group = rep.group(label, n_train)
            cells = [stat(r.steps_to[p] for r in group).text() for p in CERTAINTY_LEVELS]
            lines.append(f"| {label} | {n_train} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Prediction error |ν̂ - ν| over the evaluation phase (allowed candidates, live UAVs)",
        "",
        "Greedy uses no prediction; its row is the error of assuming ν = 1 (alone).",
        "",
        "| variant | n_train | MAE |",
        "|---|---|---|",
    ]
    for row in mae:
        lines.append(
            f"| {row['variant']} | {row['n_train']} | {row['mae_mean']:.3f} ± "
            f"{row['mae_std']:.3f} |"
        )
    lines += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figs] + [""]
    path = rep.out / "report.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path
