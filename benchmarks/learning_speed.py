"""Time per team step with learning on, 15 UAVs (paper setting): batched vs per-vehicle LM.

Runs the Sec. 8 training phase (20 x 20, eta 0.5, C 0.02, reset after 3 visits) with the OCL
estimator (pi 0.5) for ``--steps`` steps, once with all vehicles' networks trained in one
batched Levenberg-Marquardt call and once with one call per vehicle (``batched=False``), and
prints the time per team step (decision + learning) and per ``learn`` call, and the ratio.
Both use one torch thread (``--threads``). The two give the same weights (tests hold them
equal, and the largest difference is printed); only the time differs. For scale it also
times CL (one shared set, window 64 steps x 15 UAVs = 960 samples).

    .venv/bin/python benchmarks/learning_speed.py [--steps 100] [--vehicles 15] [--threads 1]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np
import torch
from numpy.typing import NDArray

from planner.decision import DecisionContext
from planner.estimators import LearningMode, Observation
from planner.learning import LearnedEstimator, LearningSettings
from planner.simulation import run_search
from planner.strategies import CooperativeStrategy
from planner.team import make_team
from planner.team_step import SearchParams
from planner.uncertainty import initial_map
from planner.viability import Area


class Timed:
    """Estimator wrapper that times ``learn``."""

    def __init__(self, inner: LearnedEstimator) -> None:
        self.inner = inner
        self.seconds = 0.0
        self.calls = 0

    def predict(self, ctx: DecisionContext) -> NDArray[np.float64]:
        """Pass through."""
        return self.inner.predict(ctx)

    def learn(self, obs: Observation, rng: np.random.Generator) -> None:
        """Time the wrapped ``learn``."""
        t = time.perf_counter()
        self.inner.learn(obs, rng)
        self.seconds += time.perf_counter() - t
        self.calls += 1


def measure(
    batched: bool, steps: int, n: int, seed: int, mode: LearningMode = "ocl"
) -> tuple[float, float, LearnedEstimator]:
    """Run ``steps`` training steps; returns seconds per team step, per learn call, estimator."""
    area = Area(20, 20, margin=1)
    x = np.floor((np.arange(n) + 0.5) * 20 / n).astype(np.int64)
    state = make_team(area, x, np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64))
    rng = np.random.default_rng(seed)
    settings = LearningSettings(mode=mode, pi=0.5)
    est = LearnedEstimator(n, settings, rng, batched=batched)
    timed = Timed(est)
    strategy = CooperativeStrategy(0.5, est)
    params = replace(SearchParams(area=area, eta=0.5, C=0.02), reset_after_visits=3)
    start = time.perf_counter()
    z0 = initial_map(area, 0.02)
    for _ in run_search(state, z0, strategy, params, rng, steps, estimator=timed):
        pass
    total = time.perf_counter() - start
    return total / steps, timed.seconds / max(timed.calls, 1), est


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--vehicles", type=int, default=15)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    measure(True, 5, args.vehicles, args.seed)  # warm-up
    step_b, learn_b, est_b = measure(True, args.steps, args.vehicles, args.seed)
    step_p, learn_p, est_p = measure(False, args.steps, args.vehicles, args.seed)
    step_c, learn_c, _ = measure(True, args.steps, args.vehicles, args.seed, mode="cl")
    diff = (est_b.nets.params - est_p.nets.params).abs().max().item()
    print(
        f"{args.vehicles} UAVs, OCL pi=0.5, {args.steps} training steps, "
        f"{args.threads} torch thread(s), window {est_b.settings.lm.window}, "
        f"{est_b.settings.lm.iterations} LM iterations, hidden {est_b.settings.hidden}"
    )
    print(f"{'':24s}{'per team step (ms)':>20s}{'per learn call (ms)':>22s}")
    print(f"{'batched (one call)':24s}{1e3 * step_b:20.2f}{1e3 * learn_b:22.2f}")
    print(f"{'per vehicle (loop)':24s}{1e3 * step_p:20.2f}{1e3 * learn_p:22.2f}")
    print(f"{'ratio per-vehicle/batched':24s}{step_p / step_b:20.2f}{learn_p / learn_b:22.2f}")
    print(f"{'CL (one set, batched)':24s}{1e3 * step_c:20.2f}{1e3 * learn_c:22.2f}")
    print(f"largest weight difference batched vs per-vehicle: {diff:.2e}")


if __name__ == "__main__":
    main()
