"""The flyability report of a flown experiment: where a search plan stops being flyable.

Each flown run (:func:`bridge.studies.experiment.execute_run` with ``flown = true``) stores a
:func:`flyability_row` in its summary. :func:`write_flyability_report` groups the runs into
points (the same settings, seeds apart) and writes into the experiment folder:

- ``flyability.csv``: per point and over its seeds, the worst of each figure: visits flown,
  in-box share, losses (count and reasons), max bank / usable bank, min airspeed / stall
  speed, p95 cross-track / cell, fallbacks, min 3D separation and its breaches;
- ``smallest_cell.csv``: per aircraft and wind, the smallest cell at which every seed flies
  at least :data:`TARGET_VISITS` of its visits and loses no aircraft (``None`` when no cell
  of the study does);
- ``flyability_<aircraft>.png``: heat maps over cell size x wind speed coloured by the worst
  seed's visits flown and by its stall margin (min airspeed / stall speed), refused points
  marked;
- ``flyability.md``: both tables, the runs counted by status, losses, refusals and failures.

A failed run (status ``"failed"``, retried by the next invocation) is left out of every figure
and listed with its error; its point counts it in ``failed`` and is not flyable.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from bridge.config.scenario import Scenario
from bridge.outputs.run_folder import SUMMARY_NAME
from bridge.studies.status import FAILED, REFUSED, run_status
from bridge.studies.tables import markdown_table, write_csv

TARGET_VISITS = 0.995
"""Share of scheduled visits every seed must fly for a cell to count as flyable.

The threshold of docs/model/flight.md, "Validation".
"""

ROW_KEYS = (
    "status", "aircraft", "cell_size_m", "wind_mps", "wind_from_deg", "margin",
    "visits_flown", "in_box", "lost", "loss_reasons", "max_bank_deg", "bank_limit_deg",
    "bank_share", "min_airspeed_mps", "stall_mps", "stall_ratio", "cross_track_p95_m",
    "p95_per_cell", "fallbacks", "min_separation_3d_m", "separation_breaches", "reason",
)
"""Fields of a run's flyability row (``runs.csv`` columns ``fly:<key>``); ``reason``: why the
run was refused or failed."""

NOT_FLOWN = (REFUSED, FAILED)
"""Statuses of runs that give no flight figures: refused before flight, failed (retried)."""


def flyability_row(summary: dict[str, Any], scenario: Scenario) -> dict[str, Any]:
    """Flatten a flown run's summary into its flyability figures (JSON-ready; m, m/s, deg)."""
    spec = scenario.flight
    models = () if spec is None else spec.model_names
    wind = None if spec is None else spec.wind
    row: dict[str, Any] = dict.fromkeys(ROW_KEYS)
    row.update(
        status=summary.get("status"), aircraft="+".join(models),
        cell_size_m=None if spec is None else float(spec.cell_size_m),
        wind_mps=0.0 if wind is None else float(wind.speed_mps),
        wind_from_deg=None if wind is None else float(wind.from_deg),
        margin=int(scenario.area.margin), reason=summary.get("reason") or summary.get("error"),
    )
    flight = summary.get("flight")
    if not flight:
        return row
    env, limits = flight["envelope"]["realised"], flight["envelope"]["limits"]
    stall = float(limits["stall_mps"])
    v_low = stall + float(env["min_airspeed_margin_mps"])
    p95 = flight["cross_track_m"].get("worst_p95", float("nan"))
    sep = flight.get("separation", {})
    row.update(
        visits_flown=flight["visit_share_flown"], in_box=flight["visit_share_in_box"],
        lost=len(flight["lost"]),
        loss_reasons="; ".join(f"{x['vehicle_id']}: {x['reason']} at {x['time_s']:.0f} s"
                               for x in flight["lost"]),
        max_bank_deg=env["max_bank_deg"], bank_limit_deg=limits["bank_deg"],
        bank_share=env["max_bank_deg"] / limits["bank_deg"],
        min_airspeed_mps=v_low, stall_mps=stall, stall_ratio=v_low / stall,
        cross_track_p95_m=p95, p95_per_cell=p95 / float(flight["cell_size_m"]),
        fallbacks=flight["fallbacks"]["fallbacks"],
        min_separation_3d_m=sep.get("min_3d_m"), separation_breaches=sep.get("breaches"),
    )
    return row


POINT_COLUMNS = (
    "aircraft", "cell_size_m", "wind_mps", "wind_from_deg", "margin", "variant", "seeds",
    "refused", "visits_flown_min", "in_box_min", "lost", "loss_reasons", "bank_share_max",
    "max_bank_deg", "bank_limit_deg", "stall_ratio_min", "min_airspeed_mps", "stall_mps",
    "p95_per_cell_max", "fallbacks", "min_separation_3d_m", "separation_breaches", "flyable",
)
"""Columns of ``flyability.csv``: one row per point, worst over its seeds.

Figures are over the seeds that flew; refused and failed seeds are left out of them, and a
point with any is not flyable (not every seed flew). The columns ``failed`` and
``failure_reasons`` are added when some run failed (so the table of a study without failures
is as it always was)."""

FAILURE_COLUMNS = ("failed", "failure_reasons")
"""Columns of ``flyability.csv`` present when some run failed."""


def _worst(rows: list[dict[str, Any]], key: str, fn: Any) -> Any:
    vals = [r[key] for r in rows if r.get(key) is not None and not _nan(r[key])]
    return fn(vals) if vals else None


def _nan(value: Any) -> bool:
    return isinstance(value, float) and math.isnan(value)


def point_table(summaries: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Group run summaries into points (same variant and parameters) with the worst figures."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for s in summaries:
        key = json.dumps([s.get("variant"), s.get("params")], sort_keys=True)
        groups.setdefault(key, []).append(s)
    table = []
    for runs in groups.values():
        rows = [r["flyability"] for r in runs]
        flown = [r for r in rows if r["status"] not in NOT_FLOWN]
        failed = [(s.get("seed"), r["reason"]) for s, r in zip(runs, rows, strict=True)
                  if r["status"] == FAILED]
        first = rows[0]
        worst_bank = max(flown, key=lambda r: r["bank_share"] or 0.0, default=None)
        worst_stall = min(flown, key=lambda r: r["stall_ratio"] or math.inf, default=None)
        lost = sum(r["lost"] or 0 for r in flown)
        visits = _worst(flown, "visits_flown", min)
        point = {
            "aircraft": first["aircraft"], "cell_size_m": first["cell_size_m"],
            "wind_mps": first["wind_mps"], "wind_from_deg": first["wind_from_deg"],
            "margin": first["margin"], "variant": runs[0].get("variant"), "seeds": len(rows),
            "refused": sum(r["status"] == REFUSED for r in rows),
            "failed": len(failed),
            "failure_reasons": " | ".join(f"seed {seed}: {why}" for seed, why in failed),
            "visits_flown_min": visits, "in_box_min": _worst(flown, "in_box", min),
            "lost": lost,
            "loss_reasons": " | ".join(r["loss_reasons"] for r in flown if r["loss_reasons"]),
            "bank_share_max": None if worst_bank is None else worst_bank["bank_share"],
            "max_bank_deg": None if worst_bank is None else worst_bank["max_bank_deg"],
            "bank_limit_deg": None if worst_bank is None else worst_bank["bank_limit_deg"],
            "stall_ratio_min": None if worst_stall is None else worst_stall["stall_ratio"],
            "min_airspeed_mps": None if worst_stall is None else worst_stall["min_airspeed_mps"],
            "stall_mps": None if worst_stall is None else worst_stall["stall_mps"],
            "p95_per_cell_max": _worst(flown, "p95_per_cell", max),
            "fallbacks": sum(r["fallbacks"] or 0 for r in flown),
            "min_separation_3d_m": _worst(flown, "min_separation_3d_m", min),
            "separation_breaches": sum(r["separation_breaches"] or 0 for r in flown),
        }
        point["flyable"] = bool(flown and len(flown) == len(rows) and lost == 0
                                and visits is not None and visits >= TARGET_VISITS)
        table.append(point)
    table.sort(key=lambda p: (p["aircraft"], p["wind_mps"], p["cell_size_m"], p["margin"]))
    return table


def smallest_cells(points: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per aircraft and wind: the smallest cell whose every seed is flyable, and the next one."""
    out = []
    keys = sorted({(p["aircraft"], p["wind_mps"]) for p in points})
    for aircraft, wind in keys:
        mine = [p for p in points if (p["aircraft"], p["wind_mps"]) == (aircraft, wind)]
        ok = sorted(p["cell_size_m"] for p in mine if p["flyable"])
        tried = sorted({p["cell_size_m"] for p in mine})
        out.append({"aircraft": aircraft, "wind_mps": wind,
                    "smallest_flyable_cell_m": ok[0] if ok else None,
                    "cells_tried": " ".join(f"{c:g}" for c in tried),
                    "flyable_cells": " ".join(f"{c:g}" for c in ok)})
    return out


def _write_csv(path: Path, rows: list[dict[str, Any]], columns: tuple[str, ...] | list[str]
               ) -> None:
    """Write ``rows`` with ``columns`` (floats to 4 significant digits)."""
    write_csv(path, columns, ({k: _fmt(r.get(k)) for k in columns} for r in rows))


def _fmt(value: Any) -> Any:
    return f"{value:.4g}" if isinstance(value, float) else value


def heat_maps(points: list[dict[str, Any]], out_dir: Path) -> list[Path]:
    """Draw per aircraft: cell size x wind speed by worst visits flown and by stall margin."""
    import matplotlib

    matplotlib.use("Agg")
    import numpy as np
    from matplotlib.figure import Figure

    paths = []
    for aircraft in sorted({p["aircraft"] for p in points}):
        mine = [p for p in points if p["aircraft"] == aircraft]
        cells = sorted({p["cell_size_m"] for p in mine})
        winds = sorted({p["wind_mps"] for p in mine})
        fig = Figure(figsize=(10, 3.8), dpi=110, layout="constrained")
        for k, (key, label, lo, hi) in enumerate((
            ("visits_flown_min", "visits flown (worst seed)", 0.95, 1.0),
            ("stall_ratio_min", "min airspeed / stall speed (worst seed)", 1.0, 1.5),
        )):
            grid = np.full((len(winds), len(cells)), np.nan)
            for p in mine:
                i, j = winds.index(p["wind_mps"]), cells.index(p["cell_size_m"])
                v = p[key]
                if v is not None:
                    old = grid[i, j]
                    grid[i, j] = v if np.isnan(old) else min(old, v)
            ax = fig.add_subplot(1, 2, k + 1)
            im = ax.imshow(grid, origin="lower", aspect="auto", cmap="RdYlGn", vmin=lo, vmax=hi)
            fig.colorbar(im, ax=ax, label=label)
            for p in mine:
                i, j = winds.index(p["wind_mps"]), cells.index(p["cell_size_m"])
                ax.text(j, i, _cell_text(p, key), ha="center", va="center", fontsize=7)
            ax.set_xticks(range(len(cells)), [f"{c:g}" for c in cells])
            ax.set_yticks(range(len(winds)), [f"{w:g}" for w in winds])
            ax.set_xlabel("cell size (m)")
            ax.set_ylabel("wind speed (m/s)")
        fig.suptitle(f"{aircraft}: flyability over cell size and wind")
        path = out_dir / f"flyability_{aircraft}.png"
        fig.savefig(path)
        paths.append(path)
    return paths


def _cell_text(point: dict[str, Any], key: str) -> str:
    """Label a heat-map cell: the point's figure ``key`` (and losses), or why no seed flew."""
    value = point[key]
    if value is None:
        return " / ".join(k for k in NOT_FLOWN if point[k]) or "n/a"
    return f"{value:.3f}" + (f"\nlost {point['lost']}" if point["lost"] else "")


def _markdown(rows: list[dict[str, Any]], columns: list[str] | tuple[str, ...]) -> str:
    """Render ``rows`` as a markdown table of ``columns`` (floats to 4 significant digits)."""
    return markdown_table(columns, ([_fmt(r.get(c)) for c in columns] for r in rows))


def write_flyability_report(out_dir: str | Path, runs_dir: str = "runs") -> Path:
    """Write ``flyability.csv``, ``smallest_cell.csv``, the heat maps and ``flyability.md``.

    ``runs_dir``: the experiment's folder of run folders (``experiment.RUNS_DIR``). Failed
    runs are counted, listed with their errors and left out of every figure.
    """
    from bridge.studies.run_table import status_line

    out = Path(out_dir)
    everything = [json.loads((p / SUMMARY_NAME).read_text(encoding="utf-8"))
                  for p in sorted((out / runs_dir).iterdir())
                  if p.is_dir() and not p.name.startswith(".") and (p / SUMMARY_NAME).is_file()]
    summaries = [s for s in everything if "flyability" in s]
    failed = [s for s in everything if run_status(s) == FAILED]
    points = point_table(summaries)
    smallest = smallest_cells(points)
    columns = _with_failures(POINT_COLUMNS, bool(failed))
    _write_csv(out / "flyability.csv", points, columns)
    small_cols = ("aircraft", "wind_mps", "smallest_flyable_cell_m", "cells_tried",
                  "flyable_cells")
    _write_csv(out / "smallest_cell.csv", smallest, small_cols)
    figures = heat_maps(points, out) if points else []
    shown = _with_failures(
        ("aircraft", "cell_size_m", "wind_mps", "seeds", "refused", "visits_flown_min",
         "in_box_min", "lost", "max_bank_deg", "bank_limit_deg", "min_airspeed_mps",
         "stall_mps", "p95_per_cell_max", "fallbacks", "min_separation_3d_m",
         "separation_breaches", "flyable"), bool(failed), reasons=False)
    lines = [
        f"# Flyability: {out.name}", "",
        f"{len(summaries)} flown runs in {len(points)} points. A point is flyable when every "
        f"seed flies at least {100 * TARGET_VISITS:g} % of its scheduled visits and loses no "
        "aircraft; figures are the worst seed's.", "",
        status_line(run_status(s) for s in everything), "",
        "## Smallest flyable cell per aircraft and wind", "", _markdown(smallest, small_cols),
        "", "## Points", "", _markdown(points, shown), "",
        *(f"![{f.stem}]({f.name})" for f in figures), "",
    ]
    reasons = [p for p in points if p["loss_reasons"]]
    if reasons:
        lines += ["## Losses", ""] + [
            f"- {p['aircraft']} {p['cell_size_m']:g} m, wind {p['wind_mps']:g} m/s: "
            f"{p['loss_reasons']}" for p in reasons] + [""]
    refused = {_where(r): r["reason"]
               for r in (x["flyability"] for x in summaries) if r["status"] == REFUSED}
    if refused:
        lines += ["## Refused before flight", ""] + [
            f"- {where}: {why}" for where, why in refused.items()] + [""]
    lines += _failed_section(failed, runs_dir)
    path = out / "flyability.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path


def _with_failures(columns: tuple[str, ...], failed: bool, *, reasons: bool = True
                   ) -> list[str]:
    """Put the failure columns after ``refused`` when some run failed (``reasons``: with why)."""
    out = list(columns)
    if failed:
        at = out.index("refused") + 1
        out[at:at] = FAILURE_COLUMNS if reasons else FAILURE_COLUMNS[:1]
    return out


def _where(row: dict[str, Any]) -> str:
    """Name a run's point in the report: aircraft, cell size and wind."""
    return f"{row['aircraft']} {row['cell_size_m']:g} m, wind {row['wind_mps']:g} m/s"


def _failed_section(failed: list[dict[str, Any]], runs_dir: str) -> list[str]:
    """List the failed runs with their point, error and traceback file (none: no lines)."""
    if not failed:
        return []
    lines = ["## Failed (left out of the figures)", ""]
    for s in failed:
        row = s.get("flyability")
        where = f"{_where(row)}, seed {s.get('seed')}" if row else "(scenario not built)"
        lines.append(f"- {where} (`{s.get('run_id')}`): {s.get('error')} (traceback: "
                     f"{runs_dir}/{s.get('run_id')}/{s.get('traceback')})")
    return [*lines, ""]
