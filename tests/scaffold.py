"""Test scaffolding, written once: small scenario texts and the CLI run in a subprocess.

Tests that need a tiny search write :func:`grid_toml` (grid-only) or :func:`flight_toml` (flown:
c172x over cells of 300 m by default) into a file; tests that need a real process run
``uavsearch`` through :func:`cli` or :func:`start_cli`, with this checkout first on the path.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
UAVSEARCH = Path(sys.executable).with_name("uavsearch")
"""The console script of the interpreter running the tests."""


def grid_toml(
    name: str, steps: int | str, *, lx: int = 6, ly: int = 5, count: int = 3,
    seed: int | None = None, kind: str = "greedy", eta: float = 0.5, C: float = 0.02,
    extra: str = "",
) -> str:
    """Return the text of a grid-only search: ``count`` vehicles on the south edge of ``lx x ly``.

    ``steps`` and ``kind`` may be ``str.format`` fields (``"{steps}"``) for a template;
    ``extra`` is appended (sections such as ``[[losses]]``).
    """
    head = f'name = "{name}"\n' + ("" if seed is None else f"seed = {seed}\n")
    return (head + f"steps = {steps}\n[area]\nlx = {lx}\nly = {ly}\n[sensor]\neta = {eta}\n"
            f'C = {C}\n[team]\ncount = {count}\nlayout = "south-edge"\n[strategy]\n'
            f'kind = "{kind}"\n' + extra)


def flight_toml(
    name: str, steps: int, ly: int = 3, flight: str = "", cell: float = 300, *,
    lx: int = 4, count: int = 2, seed: int = 5,
) -> str:
    """Return the text of a greedy flown search of ``count`` c172x over ``lx x ly`` cells.

    Defaults: two aircraft on 4 x 3 cells of 300 m, seed 5; ``flight`` ends the ``[flight]``.
    """
    return (grid_toml(name, steps, lx=lx, ly=ly, count=count, seed=seed)
            + f"[flight]\ncell_size_m = {cell}\n" + flight)


def cli_env() -> dict[str, str]:
    """Return this process's environment with the checkout first on ``PYTHONPATH``."""
    return {**os.environ, "PYTHONPATH": str(ROOT)}


def cli(args: list[str], cwd: Path = ROOT, timeout: float = 120,
        check: bool = False) -> subprocess.CompletedProcess[str]:
    """Run ``uavsearch ARGS`` in a subprocess to its end; its output captured as text."""
    return subprocess.run([str(UAVSEARCH), *args], cwd=cwd, env=cli_env(), capture_output=True,
                          text=True, timeout=timeout, check=check)


def start_cli(args: list[str], cwd: Path, **popen: object) -> subprocess.Popen[str]:
    """Start ``uavsearch ARGS`` in a subprocess (pipes for its output); the caller reaps it."""
    return subprocess.Popen([str(UAVSEARCH), *args], cwd=cwd, env=cli_env(),  # type: ignore[call-overload]
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **popen)
