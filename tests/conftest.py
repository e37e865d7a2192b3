"""Shared test scaffolding: the tiny flown search several end-to-end tests fly, output readers."""

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest
from numpy.typing import NDArray

TINY_FLIGHT = """
name = "{name}"
seed = 5
steps = {steps}
[area]
lx = 4
ly = {ly}
[sensor]
eta = 0.5
C = 0.02
[team]
count = 2
layout = "south-edge"
[strategy]
kind = "greedy"
[flight]
cell_size_m = {cell}
"""


@pytest.fixture(scope="session")
def tiny_flight_toml() -> Callable[..., str]:
    """Text of a two-c172x flown search of 4 x ``ly`` cells of ``cell`` m; ``flight`` ends it."""

    def make(name: str, steps: int, ly: int = 3, flight: str = "", cell: float = 300) -> str:
        return TINY_FLIGHT.format(name=name, steps=steps, ly=ly, cell=cell) + flight

    return make


@pytest.fixture(scope="session")
def read_tracks() -> Callable[[Path], dict[str, NDArray[Any]]]:
    """Reader of a run folder's track table (``flown_tracks.parquet`` ...) as numpy columns."""

    def read(path: Path) -> dict[str, NDArray[Any]]:
        table = pq.read_table(path)
        return {c: np.asarray(table.column(c).to_numpy()) for c in table.column_names}

    return read
