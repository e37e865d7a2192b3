"""Files a scenario names besides itself: their paths resolved, and 0/1 masks and POC tables read.

Tables are ``.csv`` (comma-separated) or ``.npy`` (header checked before any data is read),
first row northernmost; every file is checked to be a regular file under the size limit first.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import ValidationInfo

from bridge.config.errors import FieldProblem, one_line
from bridge.config.files import SHORT, check_regular
from bridge.config.limits import MAX_FLYABLE_CELLS, MAX_MASK_BYTES


def resolve_file(
    value: str, info: ValidationInfo, suffixes: tuple[str, ...], field: str = ""
) -> str:
    """Resolve a path against the scenario file's folder; it must exist and have a suffix given.

    ``field``: the key named in errors, when raised above the field itself.
    """
    base = Path((info.context or {}).get("base_dir", "."))
    path = (base / value).resolve()
    if not path.exists():
        raise FieldProblem(field, value, f"an existing file (looked for {path})")
    check_regular(path, MAX_MASK_BYTES, lambda accepted: FieldProblem(field, value, accepted))
    if path.suffix.lower() not in suffixes:
        raise FieldProblem(field, value, "a file ending in " + " or ".join(suffixes))
    return str(path)


def read_mask(path: Path) -> NDArray[np.int64]:
    """Read a 0/1 table from a ``.csv`` (comma-separated) or ``.npy`` file: (rows, columns)."""
    def problem(accepted: str) -> FieldProblem:
        return FieldProblem("prior_mask", str(path), accepted)

    check_regular(path, MAX_MASK_BYTES, problem)
    try:
        table = _read_table(path)
    except (OSError, ValueError, EOFError) as err:
        raise problem(f"a readable table of 0/1 ({one_line(err, SHORT)})") from None
    if table.ndim != 2:
        raise FieldProblem(
            "prior_mask", f"a {table.ndim}-d array", "a 2-d table of shape (ly, lx)"
        )
    if not np.isfinite(table).all() or not np.array_equal(table, np.round(table)):
        raise FieldProblem("prior_mask", "non-integer values", "a table of 0 and 1 only")
    return table.astype(np.int64)


def read_poc_table(path: Path) -> NDArray[np.float64]:
    """Read a ``.csv``/``.npy`` POC table as an (lx, ly) mass per cell, not normalised."""
    try:
        table = np.asarray(_read_table(path), dtype=np.float64)
    except (OSError, ValueError, EOFError) as err:
        raise FieldProblem("poc", str(path),
                           f"a readable numeric table ({one_line(err, SHORT)})") from None
    if table.ndim != 2:
        raise FieldProblem("poc", f"a {table.ndim}-d array", "a 2-d table of shape (ly, lx)")
    return np.asarray(table[::-1, :].T, dtype=np.float64)


def _read_table(path: Path) -> NDArray[Any]:
    """Read a ``.npy`` or comma-separated table of numbers as float64 where it is a CSV."""
    if path.suffix.lower() == ".npy":
        return _read_npy(path)
    with warnings.catch_warnings():  # an empty file warns, then fails the shape check
        warnings.simplefilter("ignore")
        return np.loadtxt(path, delimiter=",", ndmin=2, dtype=np.float64)


def _read_npy(path: Path) -> NDArray[Any]:
    """Read a ``.npy`` table of numbers (bool, integer or float), its header checked first."""
    with path.open("rb") as f:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(f)
        else:
            shape, _, dtype = np.lib.format.read_array_header_2_0(f)
    if dtype.kind not in "biuf" or dtype.hasobject:
        raise ValueError(f"holds {dtype} values; expected numbers (bool, integer or float)")
    if len(shape) == 2 and shape[0] * shape[1] > MAX_FLYABLE_CELLS:
        raise ValueError(f"shape {shape} is larger than any area")
    return np.asarray(np.load(path, allow_pickle=False))
