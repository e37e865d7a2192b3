"""What ``uavsearch`` shows on stderr while a study runs: a progress bar of runs, and its notes."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from bridge.studies.dispatch import Progress, no_progress


def study_progress(quiet: bool) -> Progress:
    """Return the study progress display: a tqdm bar of runs, or none with ``--quiet``."""
    return no_progress if quiet else _tqdm_bar


@contextmanager
def _tqdm_bar(total: int, done: int, label: str) -> Iterator[Callable[[], None]]:
    """Draw a bar of ``total`` runs from ``done``; yield the function that advances it by one."""
    from tqdm import tqdm

    with tqdm(total=total, initial=done, desc=label, unit="run") as bar:
        yield lambda: bar.update(1)


def print_note(line: str) -> None:
    """Print a study's one-line note (runs re-run or retried) on stderr."""
    sys.stderr.write(line + "\n")
