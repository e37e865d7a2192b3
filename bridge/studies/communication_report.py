"""``report.md`` of a communication experiment: degradation with radio range and message loss.

Reads ``runs.csv`` of an experiment whose grid varies ``communication.range_cells`` and
``communication.loss`` (``scenarios/experiments/communication.toml``) and writes, into the same
folder, ``degradation.csv`` (per strategy, range and loss: steps to 90 / 98 %, mean
disagreement, repeat-scan share, messages), ``degradation.png`` (steps to 90 and 98 % against
range, one panel per loss rate and level, one line per strategy) and ``report.md`` with the
table and two verdicts on the paper's rationale, each stated with the rule it was decided by.
Runs that never reach a level are censored as in the paper report (``bridge.studies.report``);
failed runs are left out of every figure, counted and listed with their error.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path
from typing import Any

from bridge.studies.run_table import failed_section, read_table, status_line, tabled_status
from bridge.studies.stats import Stat, stat, welch_t
from bridge.studies.status import FAILED
from bridge.studies.tables import markdown_table, write_csv

RANGE_KEY = "param:communication.range_cells"
LOSS_KEY = "param:communication.loss"
UNLIMITED = "unlimited"
LEVELS = (90, 98)
LEARNED = ("cl", "dl", "ocl-0.5")
COMM_FIGURES = ("mean_disagreement", "repeat_share", "sent", "delivered", "bytes",
                "final_believed_mean")
"""Communication figures of ``runs.csv`` (``comm:<name>``) averaged per condition."""
DEGRADATION_COLUMNS = ("variant", "range", "loss", "runs",
                       *(f"{k}_{level}" for level in LEVELS for k in ("steps", "sd", "reached")),
                       *COMM_FIGURES)
"""Columns of ``degradation.csv``: one row per strategy, range and loss."""


def _range_order(value: str) -> float:
    """Sort key of a range: unlimited first, then decreasing."""
    return -math.inf if value == UNLIMITED else -float(value)


Key = tuple[str, str, str]
"""(variant, range, loss)."""


def read_groups(rows: list[dict[str, str]]) -> dict[Key, list[dict[str, str]]]:
    """Group the rows of ``runs.csv`` by variant, range and loss; failed runs left out."""
    groups: dict[Key, list[dict[str, str]]] = defaultdict(list)
    for row in rows:
        if tabled_status(row) != FAILED:
            key = (row["variant"], row[RANGE_KEY], str(float(row[LOSS_KEY])))
            groups[key].append(row)
    return groups


def _values(rows: list[dict[str, str]], column: str) -> list[float | None]:
    """Read a column of ``rows`` as floats (None where empty)."""
    return [float(r[column]) if r.get(column) not in (None, "") else None for r in rows]


def _steps(rows: list[dict[str, str]], level: int) -> Stat:
    """Summarise steps to ``level`` % over the rows' seeds."""
    return stat(_values(rows, f"steps_to_{level}"))


def _penalised(rows: list[dict[str, str]], level: int) -> list[float]:
    """List steps to ``level`` %, a run that never reached it counted as ``n_eval + 1``."""
    return [v if v is not None else float(r["n_eval"]) + 1.0
            for v, r in zip(_values(rows, f"steps_to_{level}"), rows, strict=True)]


def write_communication_report(out_dir: str | Path) -> Path:
    """Write ``degradation.csv``, ``degradation.png`` and ``report.md``; return the report path."""
    out = Path(out_dir)
    table_rows = read_table(out)
    groups = read_groups(table_rows)
    variants = sorted({k[0] for k in groups}, key=_variant_order)
    ranges = sorted({k[1] for k in groups}, key=_range_order)
    losses = sorted({k[2] for k in groups}, key=float)
    table: list[dict[str, Any]] = []
    for v in variants:
        for r in ranges:
            for lo in losses:
                rows = groups.get((v, r, lo), [])
                if not rows:
                    continue
                entry: dict[str, Any] = {"variant": v, "range": r, "loss": lo, "runs": len(rows)}
                for level in LEVELS:
                    s = _steps(rows, level)
                    entry[f"steps_{level}"] = s.mean
                    entry[f"sd_{level}"] = s.std
                    entry[f"reached_{level}"] = s.reached
                for col in COMM_FIGURES:
                    entry[col] = stat(_values(rows, f"comm:{col}")).mean
                table.append(entry)
    write_csv(out / "degradation.csv", DEGRADATION_COLUMNS, table)
    figure = _plot(out, groups, variants, ranges, losses)
    lines = [
        f"# Communication experiment: {out.name}",
        "",
        "Steps are evaluation steps to 90 / 98 % true certainty (from all scans), mean ± sd over",
        "seeds; `>` marks a mean over the runs that reached the level (the others never did in",
        "the evaluation phase). Range in cells (Chebyshev; the ground station has the same range).",
        "`disagree` is the mean |z^i - z^j| over vehicle pairs, cells and steps; `repeat to 50 %`",
        "the share of scans, up to 50 % certainty, that hit an already scanned cell; `kB / run`",
        "the bytes of the delivered messages over the evaluation phase.",
        "",
        status_line(tabled_status(r) for r in table_rows),
        "",
    ]
    for level in LEVELS:
        table_md = _matrix(groups, variants, ranges, losses, level)
        lines += [f"## Steps to {level} %", "", table_md, ""]
    lines += ["## Disagreement and repeat scans", "", _side_table(groups, variants, ranges, losses),
              ""]
    if figure:
        lines += [f"![Degradation curves]({figure})", ""]
    lines += ["## Verdicts on the paper's rationale", ""]
    lines += _verdicts(groups, ranges, losses)
    failed = failed_section(table_rows)
    if failed:
        lines += ["", *failed]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _variant_order(name: str) -> tuple[int, str]:
    """Greedy, cooperative, CL, DL, OCL first, the rest by name."""
    known = ("greedy", "cooperative", "cl", "dl", "ocl-0.5")
    return (known.index(name), name) if name in known else (len(known), name)


def _matrix(groups: dict[Key, list[dict[str, str]]], variants: list[str], ranges: list[str],
            losses: list[str], level: int) -> str:
    """Markdown table: one row per strategy and loss, one column per range."""
    rows = [[v, lo, *(_steps(groups[(v, r, lo)], level).text(1) if (v, r, lo) in groups else ""
                      for r in ranges)]
            for v in variants for lo in losses]
    return markdown_table(["strategy", "loss", *(f"range {r}" for r in ranges)], rows)


def _side_table(groups: dict[Key, list[dict[str, str]]], variants: list[str],
                ranges: list[str], losses: list[str]) -> str:
    """Markdown table of disagreement, repeat share and bytes per step for each condition."""
    rows = []
    for v in variants:
        for r in ranges:
            for lo in losses:
                g = groups.get((v, r, lo))
                if not g:
                    continue
                dis = stat(_values(g, "comm:mean_disagreement")).mean
                rep = stat(_values(g, "overlap_50")).mean
                bel = stat(_values(g, "comm:final_believed_mean")).mean
                kb = stat(_values(g, "comm:bytes")).mean / 1e3
                rows.append([v, r, lo, f"{dis:.4f}", f"{rep:.3f}", f"{bel:.4f}", f"{kb:.0f}"])
    return markdown_table(["strategy", "range", "loss", "disagree", "repeat to 50 %",
                           "believed (final)", "kB / run"], rows)


def _verdicts(groups: dict[Key, list[dict[str, str]]], ranges: list[str],
              losses: list[str]) -> list[str]:
    """Decide the two verdicts, with the rule and the numbers they rest on."""
    perfect = (UNLIMITED, losses[0])
    limited = [(r, lo) for r in ranges for lo in losses if (r, lo) != perfect]
    return _ocl_verdict(groups, perfect, limited) + _cooperation_verdict(groups, limited)


def _ocl_verdict(groups: dict[Key, list[dict[str, str]]], perfect: tuple[str, str],
                 limited: list[tuple[str, str]], level: int = 98) -> list[str]:
    """Decide whether OCL loses fewer steps than CL (each against perfect links) when limited."""

    def degradation(variant: str, cond: tuple[str, str]) -> float | None:
        base = groups.get((variant, *perfect))
        rows = groups.get((variant, *cond))
        if not base or not rows:
            return None
        return float(sum(_penalised(rows, level)) / len(rows)
                     - sum(_penalised(base, level)) / len(base))

    pairs = [(c, degradation("ocl-0.5", c), degradation("cl", c)) for c in limited]
    pairs = [(c, a, b) for c, a, b in pairs if a is not None and b is not None]
    if not pairs:
        return []
    better = [c for c, a, b in pairs if a is not None and b is not None and a < b]
    link = [(c, a, b) for c, a, b in pairs if c[0] != UNLIMITED]
    lines = ", ".join(f"range {c[0]} loss {c[1]}: OCL {a:+.1f}, CL {b:+.1f}" for c, a, b in link)
    holds = len(better) > len(pairs) / 2
    return [
        "**Does OCL hold up better than CL when the link to a central learner is limited?** "
        + ("**Holds**" if holds else "**Does not hold**")
        + f": OCL loses fewer steps to {level} % than CL (against each one's own perfect-"
        f"communication run) in {len(better)} of {len(pairs)} limited conditions "
        "(rule: holds in more than half; a run that never reaches the level counts as "
        "n_eval + 1 steps).",
        "",
        f"Extra steps to {level} % against perfect communication, limited range: {lines}.",
        "",
    ]


def _cooperation_verdict(groups: dict[Key, list[dict[str, str]]],
                         limited: list[tuple[str, str]], level: int = 98) -> list[str]:
    """Decide whether the cooperative strategies reach the level sooner than greedy when limited."""
    coop = [v for v in ("cooperative", *LEARNED) if any(k[0] == v for k in groups)]
    wins: list[str] = []
    losses_: list[str] = []
    for c in limited:
        g = groups.get(("greedy", *c))
        if not g:
            continue
        for v in coop:
            rows = groups.get((v, *c))
            if not rows:
                continue
            t = welch_t(_penalised(rows, level), _penalised(g, level))
            tag = f"{v} @ range {c[0]} loss {c[1]} (t = {t:+.1f})"
            if t < -2:
                wins.append(tag)
            elif t > 2:
                losses_.append(tag)
    total = len(coop) * len(limited)
    out = [
        "**Does cooperation still beat greedy when positions are stale?** "
        + ("**Holds**" if len(wins) > total / 2 else "**Does not hold**")
        + f": of {total} (strategy, limited condition) pairs, the cooperative strategy reaches "
        f"{level} % significantly sooner than greedy (Welch t < -2 over seeds) in {len(wins)} "
        f"and significantly later (t > 2) in {len(losses_)}; the rest are level "
        "(rule: holds if sooner in more than half).",
        "",
    ]
    if wins:
        out += ["Sooner: " + "; ".join(wins) + ".", ""]
    if losses_:
        out += ["Later: " + "; ".join(losses_) + ".", ""]
    return out


def _plot(out: Path, groups: dict[Key, list[dict[str, str]]], variants: list[str],
          ranges: list[str], losses: list[str]) -> str | None:
    """Draw the degradation curves (steps vs range, per loss and level); return the file name."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not ranges or not losses:
        return None
    size = (4 * len(losses), 3.2 * len(LEVELS))
    fig, axes = plt.subplots(len(LEVELS), len(losses), figsize=size, squeeze=False, sharex=True)
    xs = list(range(len(ranges)))
    for i, level in enumerate(LEVELS):
        for j, lo in enumerate(losses):
            ax = axes[i][j]
            for v in variants:
                stats = [_steps(groups[(v, r, lo)], level) if (v, r, lo) in groups else None
                         for r in ranges]
                mean = [s.mean if s is not None else math.nan for s in stats]
                sd = [s.std if s is not None else math.nan for s in stats]
                ax.errorbar(xs, mean, yerr=sd, label=v, marker="o", capsize=2)
            ax.set_title(f"loss {lo}: steps to {level} %")
            ax.set_xticks(xs, ranges)
            ax.set_xlabel("range (cells)")
            ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    name = "degradation.png"
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    return name
