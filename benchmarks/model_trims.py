"""Which bundled JSBSim models load and trim in level flight: the README's list, measured.

Run: ``PYTHONPATH=. python benchmarks/model_trims.py [MODEL ...]`` (default: every bundled model).
For each model, the level-trim speed sweep of :func:`flight.envelope.measure_trim_range` at
500 m: its speed range, or why it failed (JSBSim cannot load it, or it trims at no speed
15-400 m/s). The pre-flight step refuses the failing ones as bad input naming flight.aircraft.
"""

from __future__ import annotations

import sys
import time

from flight.catalog import available_models
from flight.envelope import SUPPORTED_MODELS, measure_trim_range


def main(models: list[str]) -> None:
    """Trim each model and print one row per model, then the lists that trim and that do not."""
    trims, fails = [], []
    for model in models:
        start = time.perf_counter()
        try:
            r = measure_trim_range(model)
        except (RuntimeError, ValueError) as err:
            why = " ".join(str(err).split())[:70]
            print(f"{model:16s} fails  {time.perf_counter() - start:5.1f} s  {why}")
            fails.append(model)
            continue
        print(f"{model:16s} trims  {time.perf_counter() - start:5.1f} s  "
              f"{r.v_low_mps:6.1f}-{r.v_high_mps:6.1f} m/s")
        trims.append(model)
    print(f"\ntrim ({len(trims)}): {', '.join(trims)}")
    print(f"do not trim ({len(fails)}): {', '.join(fails)}")
    print(f"supported (tested to fly and track): {', '.join(SUPPORTED_MODELS)}")


if __name__ == "__main__":
    main(sys.argv[1:] or available_models())
