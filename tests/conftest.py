"""Shared test scaffolding: the tiny flown search several end-to-end tests fly, output readers."""

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest
import torch
from numpy.typing import NDArray
from scaffold import flight_toml

torch.set_num_threads(1)  # tests check behaviour; one thread each avoids contention on 2 cores


def pytest_terminal_summary(terminalreporter: Any, config: pytest.Config) -> None:
    """Print the random order's seed last, even under ``-q``, so a failing order can be rerun."""
    seed = getattr(config.option, "randomly_seed", None)
    if isinstance(seed, int):
        terminalreporter.write_line(f"random test order: rerun it with --randomly-seed={seed}")

@pytest.fixture(scope="session")
def tiny_flight_toml() -> Callable[..., str]:
    """Text of a greedy flown search of c172x (:func:`scaffold.flight_toml`)."""
    return flight_toml


@pytest.fixture(scope="session")
def read_tracks() -> Callable[[Path], dict[str, NDArray[Any]]]:
    """Reader of a run folder's track table (``flown_tracks.parquet`` ...) as numpy columns."""

    def read(path: Path) -> dict[str, NDArray[Any]]:
        table = pq.read_table(path)
        return {c: np.asarray(table.column(c).to_numpy()) for c in table.column_names}

    return read


@pytest.fixture(scope="session")
def read_geo() -> Callable[[Path], dict[str, list[NDArray[np.float64]]]]:
    """Reader of an ``.rrd`` file's map view: entity -> its GeoLineStrings / GeoPoints arrays."""
    from rerun.chunk import RrdReader

    def read(path: Path) -> dict[str, list[NDArray[np.float64]]]:
        """Read each GeoLineStrings strip / GeoPoints row as a (k, 2) ``[lat, lon]`` array."""
        out: dict[str, list[NDArray[np.float64]]] = {}
        for chunk in RrdReader(path).stream().to_chunks():
            batch = chunk.to_record_batch()
            for name in ("GeoLineStrings:line_strings", "GeoPoints:positions"):
                if name not in batch.schema.names:
                    continue
                for row in batch.column(name).to_pylist():
                    if row is None:
                        continue
                    strips = row if name.startswith("GeoLine") else [row]
                    out.setdefault(str(chunk.entity_path), []).extend(
                        np.asarray(s, dtype=np.float64) for s in strips)
        return out

    return read
