"""The paper experiment's figures (Sec. 8, Figs. 5-9), drawn from a :class:`PaperRuns`.

Figs. 5 (certainty over steps, and its first 60 steps), 7 (steps to 98 % against training
length), 6 (steps to each level, stacked) and, for the ``paths-`` variants, Figs. 8-9 (the
paths of seed 0) and the path-overlap curves. Matplotlib is imported lazily with Agg.
"""

from __future__ import annotations

import csv
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from bridge.studies.paper_runs import PaperRuns, path_kind, path_steps, stack, steps_of
from bridge.studies.stats import stat
from planner.certainty import CERTAINTY_LEVELS


def write_figures(rep: PaperRuns) -> list[str]:
    """Write the PNGs into the experiment folder; returns their file names."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    rules = [r for r in rep.rules if rep.lengths[r]]
    if rep.main and rules:
        names += [_fig5(rep, rules, plt, zoom) for zoom in (False, True)]
        names += [_fig7(rep, rules, plt), _fig6(rep, rules, plt)]
    if rep.paths:
        names += [_paths_figure(rep, plt), _overlap_figure(rep, plt)]
    return names


def _colours(rep: PaperRuns) -> dict[str, str]:
    """One colour per variant label, the same in every figure."""
    return {label: f"C{i}" for i, label in enumerate(rep.labels)}


def _fig5(rep: PaperRuns, rules: list[str], plt: Any, zoom: bool) -> str:
    """Fig. 5: certainty over evaluation steps at the longest training, one panel per rule."""
    colours = _colours(rep)
    grid = rep.grid_sizes()
    where = f"{rep.team} UAVs, {grid}" if grid else f"{rep.team} UAVs"
    fig, axes = plt.subplots(
        1, len(rules), figsize=(6.5 * len(rules), 4.5), sharey=True, squeeze=False
    )
    for ax, rule in zip(axes[0], rules, strict=True):
        longest = rep.lengths[rule][-1]
        for label in rep.labels:
            group = rep.group(label, longest, rule)
            arr = stack([rep.curves[r.run_id] for r in group if r.run_id in rep.curves])
            if arr is None:
                continue
            steps = np.arange(arr.shape[1])
            mean, sd = arr.mean(0), arr.std(0)
            ax.plot(steps, 100 * mean, color=colours[label], label=label)
            if not zoom:
                ax.fill_between(steps, 100 * (mean - sd), 100 * (mean + sd),
                                color=colours[label], alpha=0.15)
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
    return save(fig, rep.out / name)


def _fig7(rep: PaperRuns, rules: list[str], plt: Any) -> str:
    """Fig. 7: steps to 98 % against training length per variant and rule (greedy: a line)."""
    colours = _colours(rep)
    fig, ax = plt.subplots(figsize=(9, 4.5))
    styles = {"random": ("-", "o"), "first": ("--", "s")}
    for rule in rules:
        ls, marker = styles.get(rule, (":", "^"))
        for label in rep.labels:
            if label == "greedy":
                group = rep.group(label, rule=rule)
                if group:
                    s = stat(steps_of(group, 98, penalise=True))
                    ax.axhline(s.mean, color=colours[label], ls=ls, lw=1,
                               label=f"greedy ({rule})")
                continue
            pts = [(n, stat(steps_of(rep.group(label, n, rule), 98, penalise=True)))
                   for n in rep.lengths[rule]]
            ax.errorbar([n for n, _ in pts], [s.mean for _, s in pts],
                        yerr=[s.std for _, s in pts], marker=marker, ls=ls, capsize=3,
                        color=colours[label],
                        mfc="none" if rule != "random" else colours[label],
                        label=f"{label} ({rule})")
    ax.set_xlabel("training steps n_train")
    ax.set_ylabel("steps to 98 % certainty")
    ax.set_title("Fig. 7 style: steps to 98 % vs training length (mean ± sd)")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return save(fig, rep.out / "fig7_steps98_vs_training.png")


def _fig6(rep: PaperRuns, rules: list[str], plt: Any) -> str:
    """Fig. 6: steps to 50 / 75 / 90 / 98 % stacked per variant, one panel per rule and length."""
    panels = [(rule, n) for rule in rules for n in rep.lengths[rule]]
    fig, axes = plt.subplots(
        1, len(panels), figsize=(3.2 * len(panels), 4.5), sharey=True, squeeze=False
    )
    for i, (ax, (rule, n_train)) in enumerate(zip(axes[0], panels, strict=True)):
        bottom = np.zeros(len(rep.labels))
        prev = np.zeros(len(rep.labels))
        for j, p in enumerate(CERTAINTY_LEVELS):
            vals = np.array([stat(steps_of(rep.group(lb, n_train, rule), p, penalise=True)).mean
                             for lb in rep.labels])
            inc = vals - prev
            ax.bar(range(len(rep.labels)), inc, bottom=bottom, color=f"C{j}",
                   label=f"{p} %" if i == 0 else None)
            bottom = bottom + inc
            prev = vals
        ax.set_xticks(range(len(rep.labels)), rep.labels, rotation=60, fontsize=7)
        ax.set_title(f"{rule}, n_train = {n_train}", fontsize=9)
    axes[0][0].set_ylabel("steps to 50 / 75 / 90 / 98 %")
    fig.legend(loc="upper right", fontsize=8)
    return save(fig, rep.out / "fig6_steps_levels.png")


def _path_kinds(rep: PaperRuns) -> list[str]:
    """List the path variants' kinds, greedy first."""
    return sorted({path_kind(r) for r in rep.paths}, key=lambda k: (k != "greedy", k))


def _paths_figure(rep: PaperRuns, plt: Any) -> str:
    """Figs. 8-9 style paths: seed 0 of each rule and kind, over the first path steps."""
    rules = [r for r in rep.rules if any(p.tie_break == r for p in rep.paths)]
    kinds = _path_kinds(rep)
    fig, axes = plt.subplots(len(rules), len(kinds), figsize=(5 * len(kinds), 5 * len(rules)),
                             squeeze=False)
    steps_shown = path_steps(rep)
    for row, rule in enumerate(rules):
        for col, kind in enumerate(kinds):
            ax = axes[row][col]
            runs = [r for r in rep.paths if r.tie_break == rule and path_kind(r) == kind]
            if not runs:
                ax.set_axis_off()
                continue
            run = min(runs, key=lambda r: r.seed)
            folder = rep.out / "runs" / run.run_id
            resolved = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
            for vid, pts in sorted(_tracks(folder, steps_shown).items()):
                a = np.array(pts)
                ax.plot(a[:, 0], a[:, 1], marker=".", ms=3, lw=1, label=f"UAV {vid}")
                ax.plot(a[0, 0], a[0, 1], "ks", ms=4)
            lx = resolved.get("lx", 20)
            ly = resolved.get("ly", 20)
            ax.add_patch(plt.Rectangle((-0.5, -0.5), lx, ly, fill=False, ec="grey"))
            ax.set_aspect("equal")
            ax.set_title(f"{kind}, tie-break {rule} (seed {run.seed}), steps 0-{steps_shown}")
            ax.legend(fontsize=6, loc="upper right")
    return save(fig, rep.out / "fig8_9_paths.png")


def _tracks(folder: Path, steps: int) -> dict[int, list[tuple[int, int]]]:
    """Read a run's cells per vehicle up to ``steps`` from its ``paths.csv``."""
    tracks: dict[int, list[tuple[int, int]]] = defaultdict(list)
    with (folder / "paths.csv").open(encoding="utf-8") as f:
        for rec in csv.DictReader(f):
            if int(rec["step"]) <= steps:
                tracks[int(rec["vehicle_id"])].append((int(rec["x"]), int(rec["y"])))
    return tracks


def _overlap_figure(rep: PaperRuns, plt: Any) -> str:
    """Draw the path runs' share of repeat scans over steps, per kind and rule (mean ± sd)."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    colour = {k: f"C{i}" for i, k in enumerate(_path_kinds(rep))}
    for (rule, kind), arr in sorted(rep.overlap_curves().items()):
        steps = np.arange(arr.shape[1])
        mean, sd = arr.mean(0), arr.std(0)
        ls = "-" if rule == "random" else "--"
        ax.plot(steps, 100 * mean, color=colour[kind], ls=ls, label=f"{kind} ({rule})")
        ax.fill_between(steps, 100 * (mean - sd), 100 * (mean + sd), color=colour[kind],
                        alpha=0.1)
    ax.set_xlim(0, max(path_steps(rep), 1) * 2)
    ax.set_xlabel("evaluation step")
    ax.set_ylabel("repeat scans so far (% of scans)")
    ax.set_title("path overlap: share of scans on already-scanned cells (mean ± sd)")
    ax.legend(fontsize=8)
    return save(fig, rep.out / "fig9_overlap.png")


def save(fig: Any, path: Path) -> str:
    """Lay out, write and close a figure; returns its file name."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path.name
