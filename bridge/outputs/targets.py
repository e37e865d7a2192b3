"""The targets' outputs of a run: ``targets.csv``, ``final_belief.npy`` and the summary's part."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from bridge.outputs.atomic import replacing
from planner.targets import TargetTracker

TARGET_FILES = ("targets.csv", "final_belief.npy")
"""The files :func:`write_targets` writes."""


def targets_summary(tracker: TargetTracker) -> dict[str, Any]:
    """Summarise the targets: count, confirmations and their steps, false confirmations."""
    first = tracker.first_confirmed
    confirmed = first >= 0
    return {
        "count": int(first.size),
        "confirmed": int(np.count_nonzero(confirmed)),
        "first_confirmed_step": [int(s) if s >= 0 else None for s in first.tolist()],
        "all_confirmed_step": int(first.max()) if confirmed.all() else None,
        "false_confirmed_cells": int(np.count_nonzero(tracker.false_confirmed)),
        "confirm_belief": float(tracker.confirm_belief),
    }


def write_targets(path: Path, tracker: TargetTracker) -> dict[str, Any]:
    """Write ``targets.csv`` and ``final_belief.npy`` (atomically); return the summary's part."""
    first = tracker.first_confirmed
    with replacing(path / "targets.csv") as tmp, tmp.open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(("target", "x", "y", "first_confirmed_step", "final_belief"))
        belief = tracker.belief
        for i, (x, y) in enumerate(zip(tracker.tx.tolist(), tracker.ty.tolist(), strict=True)):
            step = int(first[i])
            writer.writerow((i, x, y, step if step >= 0 else "", repr(float(belief[x, y]))))
    with replacing(path / "final_belief.npy") as tmp:
        np.save(tmp, tracker.belief)
    return targets_summary(tracker)
