"""Shared test scenarios: the tiny flown search that several end-to-end tests fly."""

from collections.abc import Callable

import pytest
import torch

torch.set_num_threads(1)  # tests check behaviour; one thread each avoids contention on 2 cores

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
