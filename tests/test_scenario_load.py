"""Reading a scenario imports no JSBSim, CasADi or torch (benchmarks/scenario_load.py times it)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"
SHIPPED = sorted(SCENARIO_DIR.glob("*.toml"))
HEAVY = ("jsbsim", "casadi", "torch")

PROBE = """
import json, sys
from bridge.config.scenario import load_scenario
loaded = [path for path in sys.argv[1:] if load_scenario(path)]
print(json.dumps({"loaded": loaded, "heavy": [m for m in %r if m in sys.modules]}))
"""


def test_every_shipped_scenario_loads_without_the_flight_stack() -> None:
    """In a fresh process, loading every shipped scenario imports no heavy module."""
    out = subprocess.run(
        [sys.executable, "-c", PROBE % (HEAVY,), *map(str, SHIPPED)],
        check=True, capture_output=True, text=True,
    )
    result = json.loads(out.stdout)
    assert result["heavy"] == []
    assert set(result["loaded"]) == set(map(str, SHIPPED))
