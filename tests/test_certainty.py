"""Steps to X % (planner.certainty): one definition for curves, records and run folders."""

from pathlib import Path

import numpy as np

from bridge.outputs.run_folder import RunFolder
from planner.certainty import CERTAINTY_LEVELS, steps_to
from planner.protocol import EvalStep
from planner.uncertainty import certainty, initial_map, scan, total_uncertainty
from planner.viability import Area


def test_a_level_met_exactly_counts_although_the_float_sum_falls_short() -> None:
    area = Area(3, 1)
    z0 = initial_map(area, 0.02, np.array([[1.0], [0.4], [0.4]]))
    z1 = scan(z0, np.array([[1], [0], [0]]), 0.1)  # Z: 1.8 -> 0.9, half removed exactly
    curve = [certainty(z, total_uncertainty(z0)) for z in (z0, z1)]
    assert curve[1] < 0.5  # the rounding the tolerance is there for
    assert steps_to(curve, 50) == 1
    assert steps_to(curve, 75) is None


def test_records_report_their_own_step_numbers() -> None:
    empty = np.zeros(0, dtype=np.int64)
    recs = [
        EvalStep(s, c, 0.0, 0, 0, 0.0, 0, 0.0, 0, empty, empty, empty, empty.astype(bool))
        for s, c in ((3, 0.4), (4, 0.8), (5, 0.95))
    ]
    assert [steps_to(recs, p) for p in CERTAINTY_LEVELS] == [4, 4, 5, None]


def test_run_folder_summary_agrees_with_steps_to_on_its_own_curve(tmp_path: Path) -> None:
    curve = [0.0, 0.3, 0.5 - 1e-15, 0.76, 0.9, 0.97, 0.99]
    one = np.zeros(1, dtype=np.int64)
    with RunFolder(tmp_path / "run", {}) as run:
        for step, c in enumerate(curve):
            run.record_step(
                step, total_uncertainty=1.0 - c, certainty=c, fully_searched_cells=0,
                n_cells=4, vehicle_ids=one, x=one, y=one, heading=one, alive=one.astype(bool),
            )
        reported = run.summary("complete")["steps_to_certainty"]
    assert reported == {str(p): steps_to(curve, p) for p in CERTAINTY_LEVELS}
    assert reported == {"50": 2, "75": 3, "90": 4, "98": 6}
