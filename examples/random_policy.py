"""Run a random policy through the PettingZoo environment (trains nothing) and print its search.

    PYTHONPATH=. python examples/random_policy.py scenarios/paper-greedy.toml --seed 3

Each live agent draws a move uniformly among those its action mask allows; the script prints
the certainty every 50 steps and the first step reaching 50/75/90/98 % (or that it did not).
"""

from __future__ import annotations

import argparse

import numpy as np

from bridge.env import parallel_env


def main() -> None:
    """Drive the env of the scenario with random allowed moves until it ends."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    env = parallel_env(args.scenario, seed=args.seed)
    rng = np.random.default_rng(args.seed)
    obs, _ = env.reset()
    total = 0.0
    try:
        while env.agents:
            actions = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"])))
                       for a in env.agents}
            obs, rewards, _, _, _ = env.step(actions)
            total += sum(rewards.values())
            if env.t % 50 == 0:
                print(f"step {env.t}: certainty {env.metrics[-1]['certainty']:.4f}")
    finally:
        env.close()  # a flown scenario's aircraft (and worker processes)
    reached = {p: next((m["step"] for m in env.metrics if m["certainty"] >= p / 100), None)
               for p in (50, 75, 90, 98)}
    print(f"ended at step {env.t}, certainty {env.metrics[-1]['certainty']:.4f}, "
          f"uncertainty removed {total:.2f}; steps to {reached}")


if __name__ == "__main__":
    main()
