"""Golden outputs: shipped scenarios rerun and compared with their recorded outputs, portably.

Discrete outputs must be equal; floats within the tolerances of ``golden_compare.TOLERANCES``.
A test below shows they are tight enough to catch a 0.1 % change of one autopilot gain. For a
same-machine, bit-for-bit check of a refactor use ``golden_tool.py --against COMMIT``.

The spread was measured with ``python tests/golden_tool.py --spread`` on a 2-core AMD EPYC
(numpy X86_V3): every case under libm without AVX/FMA, numpy without its AVX2/AVX-512
kernels, torch's default kernels, 1 and 2 threads, the trajectory solver uncompiled, and the
first four together. Only libm moved the flown quickstart; only torch's kernels (and libm, less)
moved the smoke experiment's predictor errors; the grid cases (paper-greedy, plan-ahead,
targets), threads and the uncompiled solver moved nothing, and no discrete value moved under
any variant. "Other machine" is this machine against the files recorded on another one.
Largest deviation (absolute, the quantity's unit) and the tolerance chosen:

| quantity | spread | other machine | tolerance |
|---|---|---|---|
| tracks lat, lon (deg) | 1.44e-8 | 8.2e-9 | 2e-7 |
| tracks east (m) | 9.4e-4 | 5.4e-4 | 1e-2 |
| tracks north, up, alt (m) | 1.6e-3 | 9.1e-4 | 2e-2 |
| tracks airspeed (m/s) | 4.3e-4 | 2.5e-4 | 5e-3 |
| tracks bank, heading (rad; heading around the circle) | 1.7e-5 | 1.0e-5 | 2e-4 |
| flight.cross_track_m.* (m) | 2.6e-8 | 2.6e-8 | 3e-7 |
| realised max_bank_deg | 5.5e-5 | 3.1e-5 | 6e-4 |
| realised max_load_factor | 9.7e-7 | 5.5e-7 | 1e-5 |
| realised max_turn_rate_deg_s | 1.9e-5 | 1.1e-5 | 2e-4 |
| realised min_airspeed_margin_mps | 3.5e-9 | 6e-10 | 1e-7 |
| flight.separation *_m (written to 1 mm) | 0 | 0 | 2.1e-2 |
| flight.separation *time_s (written to 0.1 s) | 0 | 0 | 0.1 |
| prediction_mae, mae_packed, mae_unpacked | 8.7e-15 | 3.1e-14 | 1e-12 |
| every other float | 0 | 0 | 1e-9 relative |

The predictors' errors moved 3.6 times more between machines than under any variant here
(torch's kernels differ by CPU in ways this machine cannot show), so their tolerance is 30
times the difference to the other machine rather than 10 times the spread here.
Separation is rounded when written, so a track moving within its tolerance can move it by one
rounding unit, and its time by one 0.1 s sample. The 0.1 % nudge to the path damping ratio
moves, in 20 steps, the tracks by up to 0.15 m, cross-track statistics by up to 1.4e-3 m and
the minimum airspeed margin by 2e-5 m/s: 7 to 4,000 times the tolerances.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from golden_compare import CASES, GOLDEN, Tol, compare, produce, tolerance
from golden_tool import variant_env

GAIN_NUDGE = (
    "import dataclasses, flight.autopilot_gains as g\n"
    "_derive = g.AutopilotGains.derive\n"
    "def _nudged(*args):\n"
    "    gains = _derive(*args)\n"
    "    return dataclasses.replace(gains, path_zeta=gains.path_zeta * 1.001)\n"
    "g.AutopilotGains.derive = staticmethod(_nudged)\n"
)
"""``sitecustomize`` raising the path-following damping ratio by 0.1 % in every process."""


@pytest.mark.parametrize("case", sorted(CASES))
def test_golden_outputs_hold(case: str, tmp_path: Path) -> None:
    produce(case, tmp_path / case)
    problems = compare(case, GOLDEN / case, tmp_path / case).problems()
    assert not problems, f"{case} differs from its golden outputs:\n" + "\n".join(problems)


def test_a_tenth_of_a_percent_on_one_autopilot_gain_fails_the_comparison(
    tmp_path: Path,
) -> None:
    """The float tolerances are no looser than needed: a 0.1 % gain change is caught.

    Both runs are the quickstart cut to 20 steps, compared with the quickstart's tolerances.
    """
    plain, nudged, short = tmp_path / "plain", tmp_path / "nudged", ("--steps", "20")
    produce("quickstart", plain, extra=short)
    produce("quickstart", nudged, env=variant_env({}, GAIN_NUDGE, tmp_path / "site"),
            extra=short)
    c = compare("quickstart", plain, nudged)
    assert c.discrete == []  # the same cells were flown
    moved = {q for q, d in c.floats.items() if d.failed}
    assert any(q.startswith("flown_tracks.parquet:") for q in moved), c.problems()
    assert any(q.startswith("summary.json:flight.") for q in moved), c.problems()


def test_the_comparison_holds_discrete_values_exactly_and_floats_by_tolerance(
    tmp_path: Path,
) -> None:
    """A changed integer cell fails; a float moved within its tolerance passes, beyond fails."""
    exp, act = tmp_path / "exp", tmp_path / "act"
    for d in (exp, act):
        d.mkdir()
    (exp / "metrics.csv").write_text("step,certainty\n0,0.5\n1,0.75\n")
    tol = tolerance("metrics.csv:certainty")
    inside = 0.75 + 0.5 * (tol.abs + tol.rel * 0.75)
    (act / "metrics.csv").write_text(f"step,certainty\n0,0.5\n1,{inside!r}\n")
    for name in ("paths.csv", "final_map.npy", "summary.json"):
        src = GOLDEN / "paper-greedy" / name
        for d in (exp, act):
            (d / name).write_bytes(src.read_bytes())
    assert compare("paper-greedy", exp, act).problems() == []
    (act / "metrics.csv").write_text("step,certainty\n0,0.5\n2,0.75\n")
    assert compare("paper-greedy", exp, act).discrete
    outside = 0.75 + 2.0 * (tol.abs + tol.rel * 0.75) + 1e-12
    (act / "metrics.csv").write_text(f"step,certainty\n0,0.5\n1,{outside!r}\n")
    assert compare("paper-greedy", exp, act).problems()


def test_tolerance_treats_nan_and_infinity_as_values() -> None:
    t = Tol(abs=1.0)
    assert t.holds(float("nan"), float("nan"))
    assert not t.holds(float("nan"), 0.0)
    assert t.holds(float("inf"), float("inf"))
    assert not t.holds(float("inf"), 1e308)
    around = Tol(abs=1e-3, period=2 * math.pi)
    assert around.holds(2 * math.pi - 1e-4, 1e-4) and not around.holds(math.pi, 0.0)
