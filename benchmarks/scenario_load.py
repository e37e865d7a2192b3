"""Time reading each shipped scenario (after imports) and list the heavy modules it imported.

Run with the package on the path, e.g. ``PYTHONPATH=. python benchmarks/scenario_load.py``;
point PYTHONPATH at another checkout to measure it the same way (the before/after figures in
the README). Each scenario is read in its own fresh process: the first and best of
``--repeat`` reads.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

PROBE = """
import json, sys, time
from bridge.config.scenario import load_scenario
times = []
for _ in range(int(sys.argv[2])):
    start = time.perf_counter()
    load_scenario(sys.argv[1])
    times.append(time.perf_counter() - start)
print(json.dumps({"times": times,
                  "heavy": [m for m in ("jsbsim", "casadi", "torch") if m in sys.modules]}))
"""


def measure(path: Path, repeat: int) -> tuple[list[float], list[str]]:
    """Read ``path`` ``repeat`` times in a fresh process: the times (s), heavy modules imported."""
    out = subprocess.run(
        [sys.executable, "-P", "-c", PROBE, str(path), str(repeat)],  # -P: not the cwd
        check=True, capture_output=True, text=True,
    )
    result = json.loads(out.stdout)
    return [float(t) for t in result["times"]], [str(m) for m in result["heavy"]]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", type=Path, nargs="*",
                        default=sorted((ROOT / "scenarios").glob("*.toml")))
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print(f"{'scenario':<24} {'first ms':>9} {'best ms':>8}  heavy modules imported")
    for path in args.scenarios:
        times, heavy = measure(path, args.repeat)
        print(f"{path.stem:<24} {1e3 * times[0]:9.1f} {1e3 * min(times):8.1f}  "
              f"{', '.join(heavy) or 'none'}")

if __name__ == "__main__":
    main()
