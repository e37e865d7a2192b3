"""The training phase's outputs (Sec. 8 protocol): ``train.csv`` and the summary's part."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

from bridge.outputs.atomic import replacing
from planner.protocol import ProtocolSettings, TrainStep


def write_training(
    path: Path, steps: list[TrainStep], protocol: ProtocolSettings, copies: int
) -> dict[str, Any]:
    """Write ``train.csv`` (step, certainty, copies) into ``path``; return the summary's part."""
    with replacing(path / "train.csv") as tmp, tmp.open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(("step", "certainty", "copies"))
        for s in steps:
            writer.writerow((s.step, f"{s.certainty:.6f}", s.copies))
    return {
        "n_train": protocol.n_train,
        "n_eval": protocol.n_eval,
        "reset_after_visits": protocol.reset_after_visits,
        "copies": copies,
    }
