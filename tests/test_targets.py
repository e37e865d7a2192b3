"""Targets: detection model, belief, first confirmation step."""

import numpy as np
import pytest

from planner.evidential import SensorBPA
from planner.targets import DetectionModel, TargetTracker, sense, target_mask
from planner.viability import Area


def test_perfect_sensor_confirms_at_the_fourth_detection():
    area = Area(5, 4)
    tracker = TargetTracker(area, [1, 3], [2, 0], DetectionModel(1.0, 0.0), SensorBPA.of(0.5, 0.5))
    rng = np.random.default_rng(0)
    counts = np.zeros((5, 4), dtype=np.int64)
    counts[1, 2] = 1  # one look per step at the first target only
    counts[0, 0] = 1  # and at an empty cell
    for step in range(1, 7):
        tracker.observe(counts, step, rng)
    # m(F) after k detections is 1 - 0.5**k: 0.9375 >= 0.9 first at k = 4.
    assert tracker.first_confirmed.tolist() == [4, -1]
    assert tracker.belief[1, 2] == pytest.approx(1 - 0.5**6)
    assert tracker.belief[0, 0] == 0.0 and not tracker.false_confirmed.any()


def test_false_alarms_are_counted_as_false_confirmations():
    area = Area(3, 3)
    tracker = TargetTracker(area, [2], [2], DetectionModel(1.0, 1.0), SensorBPA.of(0.7, 0.5))
    rng = np.random.default_rng(1)
    counts = np.ones((3, 3), dtype=np.int64)
    tracker.observe(counts, 0, rng)
    tracker.observe(counts, 1, rng)
    assert tracker.first_confirmed.tolist() == [1]
    assert tracker.false_confirmed.sum() == 8


def test_detection_frequencies_follow_the_model():
    area = Area(2, 1)
    mask = target_mask(area, np.array([0]), np.array([0]))
    counts = np.array([[20000], [20000]])
    det, miss = sense(counts, mask, DetectionModel(0.8, 0.1), np.random.default_rng(2))
    assert det[0, 0] / 20000 == pytest.approx(0.8, abs=0.02)
    assert det[1, 0] / 20000 == pytest.approx(0.1, abs=0.02)
    np.testing.assert_array_equal(det + miss, counts)


def test_bad_target_settings_refused():
    area = Area(3, 3)
    with pytest.raises(ValueError, match="searched area"):
        TargetTracker(area, [3], [0], DetectionModel(), SensorBPA.of(0.5, 0.5))
    with pytest.raises(ValueError, match="p_detect"):
        DetectionModel(1.5, 0.0)
    with pytest.raises(ValueError, match="confirm_belief"):
        TargetTracker(area, [0], [0], DetectionModel(), SensorBPA.of(0.5, 0.5), confirm_belief=1.0)
