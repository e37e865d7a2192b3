"""The PettingZoo environment flown: API and seed tests, the twin of ``fly_search``."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from bridge.config.scenario import load_scenario
from bridge.env import SearchEnv, parallel_env, strategy_actions
from bridge.loop.closed_loop import fly_search
from flight.fleet import Fleet

SABOTAGE = '[[flight.failures]]\nvehicle = 0\nstep = 2\nkind = "guidance"\n'
"""Vehicle 0 ignores its waypoints from step 2: it goes off plan, then leaves the area."""

LOSS = "[[losses]]\nvehicle = 2\nstep = 4\n"


@pytest.fixture
def flown(tmp_path: Path, tiny_flight_toml: Callable[..., str]) -> Callable[..., Path]:
    """Write a tiny flown scenario (``flight`` ends its ``[flight]``, ``extra`` follows it)."""

    def make(steps: int, *, flight: str = "", extra: str = "", count: int = 2, lx: int = 4,
             ly: int = 3) -> Path:
        path = tmp_path / "flown.toml"
        text = tiny_flight_toml("flown-env", steps, ly, flight + "\n" + extra, lx=lx,
                                count=count, seed=3)
        path.write_text(text, encoding="utf-8")
        return path

    return make


def drive(env: SearchEnv) -> list[dict[str, np.ndarray]]:
    """Run the env to its end with the scenario's strategy; each step's observations' states."""
    obs, _ = env.reset()
    states = [{a: o["observation"]["state"] for a, o in obs.items()}]
    while env.agents:
        obs = env.step(strategy_actions(env))[0]
        states.append({a: o["observation"]["state"] for a, o in obs.items() if a in env.agents})
    return states


def test_parallel_api(flown: Callable[..., Path]) -> None:
    parallel_api_test(parallel_env(flown(3)), num_cycles=3)


def test_parallel_seed(flown: Callable[..., Path]) -> None:
    path = flown(3)
    parallel_seed_test(lambda: parallel_env(path, target=None), num_cycles=3)


def test_two_resets_fly_the_same_search(flown: Callable[..., Path]) -> None:
    env = parallel_env(flown(3), target=None)
    first, second = drive(env), drive(env)
    assert len(first) == len(second) == 4
    for a, b in zip(first, second, strict=True):
        assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    env.close()


@pytest.mark.parametrize("extra", [SABOTAGE, SABOTAGE + LOSS])
def test_the_strategy_through_the_flown_env_is_fly_search(
    flown: Callable[..., Path], extra: str
) -> None:
    path = flown(9, extra=extra, count=3, lx=5, ly=4)
    env = parallel_env(path, target=None)
    states = drive(env)
    assert env.world is not None
    record = env.world.log.record()
    twin = fly_search(load_scenario(path))
    assert record.steps == twin.steps == 9
    np.testing.assert_array_equal([m["certainty"] for m in env.metrics], twin.certainty)
    np.testing.assert_array_equal(record.z, twin.z)
    for a, b in ((record.flown_x, twin.flown_x), (record.flown_y, twin.flown_y),
                 (record.flown_o, twin.flown_o), (record.alive, twin.alive)):
        np.testing.assert_array_equal(a, b)
    assert {loss.vehicle_id for loss in record.losses} == ({0} if extra == SABOTAGE else {0, 2})
    assert twin.replans.any()  # vehicle 0 went off plan and was re-planned from where it was
    area = load_scenario(path).grid
    for t, seen in enumerate(states):  # each observation starts from the flown cell and heading
        for agent, st in seen.items():
            k = int(agent.removeprefix("uav_"))
            was = (twin.flown_x[t, k], twin.flown_y[t, k], twin.flown_o[t, k])
            assert area.is_viable(*st[:3]), (t, agent)  # or the nearest viable state to it
            assert tuple(st[:3]) == was or not area.is_viable(*was), (t, agent)


def test_lost_aircraft_leave_agents_and_rewards_share_what_flown_scans_removed(
    flown: Callable[..., Path],
) -> None:
    path = flown(9, flight="footprint_radius_m = 200", extra=SABOTAGE, count=3, lx=5, ly=4)
    env = parallel_env(path, target=None)
    env.reset()
    before, gone = env.metrics[-1]["total_uncertainty"], False
    while env.agents:
        _, rewards, terms, _, _ = env.step(strategy_actions(env))
        after = env.metrics[-1]["total_uncertainty"]
        assert sum(rewards.values()) == pytest.approx(before - after, abs=1e-12)
        before = after
        if terms.get("uav_0"):
            gone = True
            assert "uav_0" not in env.agents and env.agents == ["uav_1", "uav_2"]
    assert gone and env.possible_agents == ["uav_0", "uav_1", "uav_2"]
    env.close()


def test_the_fleet_is_closed_by_close_and_when_a_step_fails(
    flown: Callable[..., Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    env = parallel_env(flown(4, flight="workers = 2"))
    env.reset()
    assert env.world is not None and env.world.fleet is not None
    (worker,) = env.world.fleet._crew._procs
    env.step(strategy_actions(env))

    def broken(self: Fleet, orders: object) -> None:
        raise RuntimeError("an aircraft stack failed")

    monkeypatch.setattr(Fleet, "step", broken)
    with pytest.raises(RuntimeError, match="stack failed"):
        env.step(strategy_actions(env))
    assert env.world.fleet is None and not worker.is_alive()
    monkeypatch.undo()
    env.reset()
    (worker,) = env.world.fleet._crew._procs
    env.close()
    assert env.world.fleet is None and not worker.is_alive()
