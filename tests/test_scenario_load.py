"""Reading a scenario is cheap: no JSBSim, CasADi or torch, and well under a second."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"
SHIPPED = sorted(SCENARIO_DIR.glob("*.toml"))
HEAVY = ("jsbsim", "casadi", "torch")

PROBE = """
import json, sys, time
from bridge.config.scenario import load_scenario
times = {}
for path in sys.argv[1:]:
    start = time.perf_counter()
    load_scenario(path)
    times[path] = time.perf_counter() - start
print(json.dumps({"times": times, "heavy": [m for m in %r if m in sys.modules]}))
"""


def test_every_shipped_scenario_loads_without_the_flight_stack() -> None:
    """In a fresh process, loading every shipped scenario imports no heavy module.

    The time bound is loose (the target is 50 ms; ``benchmarks/scenario_load.py`` measures).
    """
    out = subprocess.run(
        [sys.executable, "-c", PROBE % (HEAVY,), *map(str, SHIPPED)],
        check=True, capture_output=True, text=True,
    )
    result = json.loads(out.stdout)
    assert result["heavy"] == []
    assert set(result["times"]) == set(map(str, SHIPPED))
    slow = {p: t for p, t in result["times"].items() if t > 0.5}
    assert not slow, slow
