"""Every bundled model that trims, flown: what validate accepts, and whether it then flies.

Run: ``PYTHONPATH=. python benchmarks/model_flights.py [--steps N] [MODEL ...]`` (default: the
26 models that trim, ``benchmarks/model_trims.py``). For each, the quickstart scenario
(3 aircraft, 8 x 6 cells, cooperative) with ``flight.aircraft`` set to the model and ``steps``
to N (default 8), through the command line as a user would: ``validate`` at the shipped 300 m
cells; if refused for the cell size, again at 1.05 x the smallest cell it names (and, if then
refused for the base altitude, at the base it names); then ``run`` (flown) and, if asked with
``--fly``, ``validate --fly``. One row per model: what validate said, the mission's status,
visits flown, in-box share, max bank against the limit, the least airspeed margin, losses.
Models other than c172x, t6texan2 and T37 fly on generic limits and untested autopilot gains.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
TRIMMING = ("737 787-8 A320 A4 B747 Boeing314 Camel Concorde DHC6 F4N F80C J3Cub MD11 OV10 T37 "
            "T38 XB-70 c172p c172r c172x c182 f15 f16 global5000 pa28 t6texan2").split()
"""The bundled models that trim level (jsbsim 1.3.3, ``benchmarks/model_trims.py``)."""
CLI = [str(Path(sys.executable).with_name("uavsearch"))]


def uavsearch(*args: str) -> subprocess.CompletedProcess[str]:
    """Run the command line in a fresh process, as a user would."""
    return subprocess.run([*CLI, *args], cwd=ROOT, capture_output=True, text=True, timeout=1800)


def accepted_scenario(model: str, steps: int, folder: Path) -> tuple[Path, str]:
    """Write quickstart for ``model``; follow validate's cell and base suggestions once each."""
    text = (ROOT / "scenarios/quickstart.toml").read_text(encoding="utf-8")
    text = text.replace('aircraft = "c172x"', f'aircraft = "{model}"')
    text = re.sub(r"(?m)^steps = \d+", f"steps = {steps}", text)
    path = folder / f"{model}.toml"
    path.write_text(text, encoding="utf-8")
    said = []
    for pattern, key in ((r"cell_size_m = [\d.]+: expected at least (\d+) m", "cell_size_m"),
                         (r"base_altitude_m = [\d.]+: .* so at least about (\d+) m",
                          "base_altitude_m")):
        done = uavsearch("validate", str(path))
        found = re.search(pattern, done.stderr)
        if done.returncode != 2 or found is None:
            break
        value = float(found.group(1)) * (1.05 if key == "cell_size_m" else 1.0) + (
            0.0 if key == "cell_size_m" else 10.0)
        said.append(f"{key} {value:.0f}")
        text = re.sub(rf"(?m)^{key} = [\d.]+", f"{key} = {value:.0f}.0", text)
        path.write_text(text, encoding="utf-8")
    return path, ", ".join(said)


def flight_row(model: str, steps: int, fly: bool, folder: Path) -> dict[str, Any]:
    """Validate (following its suggestions), fly, and summarise one model."""
    path, changed = accepted_scenario(model, steps, folder)
    done = uavsearch("validate", str(path))
    row: dict[str, Any] = {"model": model, "changed": changed or "-",
                           "validate": {0: "flyable", 1: "NOT flyable", 2: "refused"}.get(
                               done.returncode, f"exit {done.returncode}")}
    if done.returncode == 2:
        row["why"] = done.stderr.strip().split(": expected ")[-1][:90]
        return row
    if fly:
        row["validate --fly"] = {0: "flyable", 1: "NOT flyable"}.get(
            uavsearch("validate", "--fly", str(path)).returncode, "?")
    out = folder / f"{model}-run"
    run = uavsearch("run", str(path), "--quiet", "--no-plots", "--out", str(out))
    if run.returncode != 0:
        row["status"] = f"exit {run.returncode}: {run.stderr.strip()[-90:]}"
        return row
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    f = summary["flight"]
    env = f["envelope"]
    row.update(status=summary.get("status", "complete"), visits=f["visit_share_flown"],
               in_box=f["visit_share_in_box"], bank=env["realised"]["max_bank_deg"],
               bank_limit=env["limits"]["bank_deg"],
               margin=env["realised"]["min_airspeed_margin_mps"],
               lost=", ".join(sorted({x["reason"] for x in f["lost"]})) or "-")
    return row


def main() -> None:
    """Print one row per model, then the counts."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="*", default=list(TRIMMING))
    parser.add_argument("--steps", type=int, default=8, help="steps flown per mission")
    parser.add_argument("--fly", action="store_true", help="also run validate --fly")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rows = [flight_row(m, args.steps, args.fly, Path(tmp)) for m in args.models]
    for r in rows:
        if "why" in r:
            print(f"{r['model']:<11} refused: {r['why']}")
            continue
        print(f"{r['model']:<11} {r['changed']:<36} validate {r['validate']:<11} "
              + (f"--fly {r['validate --fly']:<11} " if args.fly else "")
              + (f"{r['status']}" if "visits" not in r else
                 f"{r['status']:<9} visits {100 * r['visits']:5.1f} % in box "
                 f"{100 * r['in_box']:5.1f} % bank {r['bank']:5.1f}/{r['bank_limit']:4.1f} "
                 f"margin {r['margin']:5.1f} m/s lost {r['lost']}"))
    flown = [r for r in rows if "visits" in r]
    clean = [r for r in flown if r["status"] == "complete" and r["visits"] >= 0.995]
    print(f"models {len(rows)}: refused at every cell {len(rows) - len(flown)}, flown "
          f"{len(flown)}, of which all visits flown with no loss {len(clean)}")


if __name__ == "__main__":
    main()
