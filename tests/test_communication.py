"""Limited communication: exact merging, the perfect-communication twin, bad input, links."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bridge.build import build_search
from bridge.config.scenario import InputError, load_scenario, scenario_from_dict
from planner.communication import Communication, CommunicationSettings, GroundStation
from planner.decision import build_context
from planner.knowledge import TeamKnowledge, disagreement
from planner.layouts import south_edge_layout
from planner.simulation import run_search
from planner.strategies import GreedyStrategy
from planner.team import make_team
from planner.team_step import SearchParams
from planner.viability import Area

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
GRID_SHIPPED = [p for p in sorted(SCENARIOS.glob("*.toml")) if load_scenario(p).flight is None]
STEPS = 40
FORCED = CommunicationSettings(range_cells=1e9, forget_after=0)
"""Perfect in effect (all in range, nothing lost, no delay) but through per-vehicle knowledge."""


def _run(path: Path, comm: dict | None, forced: bool = False) -> list:
    data = load_scenario(path, steps=STEPS).model_dump(mode="json")
    data["communication"] = comm  # a shipped limited section is replaced too
    scenario = scenario_from_dict(data, source=path.stem, base_dir=path.parent)
    parts = build_search(scenario)
    parts.train()
    if forced:
        parts.communication = Communication(FORCED, np.random.default_rng(0))
    return list(run_search(parts.team, parts.z_prior, parts.strategy, parts.params, parts.rng,
                           parts.steps, estimator=parts.estimator, losses=parts.losses,
                           communication=parts.communication))


@pytest.mark.parametrize("path", GRID_SHIPPED, ids=lambda p: p.stem)
def test_perfect_communication_is_the_shared_map_bit_for_bit(path: Path) -> None:
    """Twin: no section, the default one and (q = 1) per-vehicle knowledge agree exactly."""
    shared = _run(path, None)
    twins = [_run(path, {})]
    if load_scenario(path).strategy.plan_ahead == 1:
        twins.append(_run(path, {}, forced=True))
    for twin in twins:
        assert len(twin) == len(shared)
        for a, b in zip(shared, twin, strict=True):
            assert np.array_equal(a.state.x, b.state.x) and np.array_equal(a.state.o, b.state.o)
            assert np.array_equal(a.z, b.z), f"step {a.step}: max diff {np.abs(a.z - b.z).max()}"
            assert a.certainty == b.certainty
    forced = twins[-1]
    for rec in forced:  # every live vehicle's own map is the shared one
        assert rec.comms is not None and rec.comms.disagreement == 0.0
        live = rec.comms.believed[rec.state.alive]
        assert np.all(live == rec.certainty)


def _knowledge() -> tuple[TeamKnowledge, Area]:
    area = Area(6, 5, 1)
    team = make_team(area, *south_edge_layout(area, 3))
    kn = TeamKnowledge(area, np.ones((6, 5)), 0.5, 3, 1, 10)
    rng = np.random.default_rng(3)
    state = team
    strat = GreedyStrategy(0.5)
    z = np.ones((6, 5))
    for step in range(5):
        kn.scan(step, state)
        from planner.team_step import advance, decide

        moves, _ = decide(state, z, strat, area, rng)
        state = advance(state, moves)
    return kn, area


def _brute_counts(kn: TeamKnowledge) -> np.ndarray:
    out = np.zeros_like(kn.counts)
    for i in range(kn.n):
        for j in range(kn.n):
            for s in range(kn.clock[i, j] + 1):
                c = kn.log[j, s]
                if c >= 0:
                    out[i, c] += 1
    return out


def test_merge_is_exact_idempotent_and_order_free() -> None:
    kn, _ = _knowledge()
    snap = kn.snapshot()
    a, b = _knowledge()[0], _knowledge()[0]
    senders, receivers = np.array([0, 2, 1]), np.array([1, 1, 2])
    a.merge(senders, receivers, snap, relay=True)
    a.merge(senders, receivers, snap, relay=True)  # re-delivery changes nothing
    for k in (2, 1, 0):  # one at a time, other order
        b.merge(senders[k : k + 1], receivers[k : k + 1], snap, relay=True)
    for x in (a, b):
        assert np.array_equal(x.counts, _brute_counts(x))
    assert np.array_equal(a.clock, b.clock) and np.array_equal(a.counts, b.counts)
    assert np.array_equal(a.pic_step, b.pic_step) and np.array_equal(a.pic_x, b.pic_x)
    beliefs = a.beliefs()
    np.testing.assert_array_equal(beliefs, np.power(0.5, a.counts))


def test_without_relay_only_own_news_passes() -> None:
    kn, _ = _knowledge()
    snap = kn.snapshot()
    snap.clock[0, 2] = 4  # vehicle 0 knows 2's scans, but does not pass them on
    kn.merge(np.array([0]), np.array([1]), snap, relay=False)
    assert kn.clock[1, 0] == 4 and kn.clock[1, 2] == -1


def test_disagreement_is_the_pairwise_mean() -> None:
    rng = np.random.default_rng(1)
    maps = rng.random((5, 7))
    alive = np.array([True, True, False, True, True])
    live = maps[alive]
    brute = np.mean([np.abs(live[i] - live[j]).mean() for i in range(4) for j in range(i + 1, 4)])
    assert disagreement(maps, alive) == pytest.approx(brute, rel=1e-12)


def test_limited_communication_degrades_knowledge_not_truth() -> None:
    area = Area(12, 12, 1)
    params = SearchParams(area, 0.5, 0.02)
    team = make_team(area, *south_edge_layout(area, 6))
    comm = Communication(CommunicationSettings(range_cells=1, loss=0.5), np.random.default_rng(2))
    recs = list(run_search(team, np.ones((12, 12)), GreedyStrategy(0.5), params,
                           np.random.default_rng(0), 60, communication=comm))
    last = recs[-1].comms
    assert last is not None
    assert last.disagreement > 0
    assert np.nanmax(last.believed) <= recs[-1].certainty + 1e-12  # nobody knows more than all
    assert sum(r.comms.lost for r in recs if r.comms) > 0


def test_cl_unlinked_vehicle_predicts_alone() -> None:
    from planner.learning import LearnedEstimator, LearningSettings

    area = Area(8, 8, 1)
    team = make_team(area, *south_edge_layout(area, 4))
    est = LearnedEstimator(4, LearningSettings(mode="cl"), np.random.default_rng(0))
    ctx = build_context(team, np.ones((8, 8)), area)
    from dataclasses import replace

    linked = np.array([True, False, True, False])
    pred = est.predict(replace(ctx, linked=linked))
    assert np.all(pred[~linked] == 1.0)
    np.testing.assert_array_equal(pred[linked], est.predict(ctx)[linked])


def test_station_needs_range_and_relay() -> None:
    from planner.communication import station_links

    x, y = np.array([0, 1, 5]), np.array([0, 0, 0])
    alive = np.ones(3, dtype=bool)
    delivered = np.zeros((3, 3), dtype=bool)
    delivered[1, 0] = True  # 1 reaches 0, which is at the station
    rng = np.random.default_rng(0)
    s = CommunicationSettings(range_cells=1, station=GroundStation(0, 0, 0), relay=True)
    assert station_links(x, y, alive, s, delivered, rng).tolist() == [True, True, False]
    s = CommunicationSettings(range_cells=1, station=GroundStation(0, 0, 0), relay=False)
    assert station_links(x, y, alive, s, delivered, rng).tolist() == [True, False, False]


@pytest.mark.parametrize(
    ("comm", "field"),
    [
        ({"range_cells": -1}, "communication.range_cells"),
        ({"loss": 1.5}, "communication.loss"),
        ({"delay_steps": -2}, "communication.delay_steps"),
        ({"station": {"x": 400, "y": 0}}, "communication.station"),
        ({"station": {"x": 0, "y": 0, "range_cells": -3}}, "communication.station.range_cells"),
    ],
)
def test_bad_communication_is_refused_in_one_line(comm: dict, field: str) -> None:
    data = load_scenario(SCENARIOS / "paper-greedy.toml").model_dump(mode="json")
    data["communication"] = comm
    with pytest.raises(InputError) as err:
        scenario_from_dict(data, source="x")
    message = str(err.value)
    assert "\n" not in message and field in message


def test_flown_scenario_takes_its_range_in_metres() -> None:
    data = load_scenario(SCENARIOS / "quickstart.toml").model_dump(mode="json")
    data["communication"] = {"range_cells": 3}
    with pytest.raises(InputError, match=r"communication\.range_cells"):
        scenario_from_dict(data, source="x", base_dir=SCENARIOS)
    for accepted in ({}, {"range_m": 900}, {"range_cells": "unlimited", "loss": 0.2}):
        data["communication"] = accepted
        scenario_from_dict(data, source="x", base_dir=SCENARIOS)


def test_communication_experiment_writes_its_report(tmp_path: Path) -> None:
    exp = tmp_path / "comm.toml"
    base = (SCENARIOS / "paper-greedy.toml").as_posix()
    small = '"team.count" = 4, "area.lx" = 8, "area.ly" = 8'
    learned = 'strategy = { kind = "cooperative", estimator = "learned" }'
    station = '"communication.station" = { x = 0, y = 0 }'
    cl = 'steps = 30, learning = { mode = "cl", n_train = 4 }'
    ocl = 'steps = 30, learning = { mode = "ocl", pi = 0.5, n_train = 4 }'
    exp.write_text(f"""
name = "comm-small"
report = "communication"
bases = ["{base}"]
seeds = 2
workers = 1
[grid]
"communication.range_cells" = ["unlimited", 1]
"communication.loss" = [0.0, 0.5]
[[variants]]
name = "greedy"
set = {{ {small}, strategy = {{ kind = "greedy" }}, steps = 30, learning = {{ n_train = 0 }} }}
[[variants]]
name = "cl"
set = {{ {small}, {learned}, {station}, {cl} }}
[[variants]]
name = "ocl-0.5"
set = {{ {small}, {learned}, {ocl} }}
""", encoding="utf-8")
    from bridge.studies.communication_report import write_communication_report
    from bridge.studies.experiment import run_experiment

    out = run_experiment(exp, out=tmp_path / "out")
    report = write_communication_report(out).read_text(encoding="utf-8")
    assert "## Steps to 90 %" in report and "OCL hold up better than CL" in report
    assert "range 1" in report and (out / "degradation.png").is_file()
    rows = (out / "runs.csv").read_text(encoding="utf-8").splitlines()
    assert len(rows) == 1 + 3 * 2 * 2 * 2 and "comm:mean_disagreement" in rows[0]
