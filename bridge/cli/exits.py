"""Exit statuses of ``uavsearch``: 0 done, 1 failed, 2 bad input, 130 Ctrl-C, 143 SIGTERM."""

from __future__ import annotations

import signal
import sys
from typing import TYPE_CHECKING

from bridge.cli.messages import failed_runs_line
from bridge.studies.status import ERROR_FILE

if TYPE_CHECKING:
    from bridge.studies.experiment import StudyOutcome

EXIT_USAGE = 2
"""Exit status for a bad scenario, bad arguments or an unusable output folder (argparse: 2)."""

EXIT_FAILED = 1
"""Exit status for a run that failed part way, a study with failed runs, or an unexpected error."""

EXIT_INTERRUPTED = 128 + signal.SIGINT
"""Exit status after Ctrl-C (SIGINT): 130, the shell convention."""

EXIT_TERMINATED = 128 + signal.SIGTERM
"""Exit status after SIGTERM (``kill``, ``timeout``, batch schedulers): 143."""


def stopped_status(signum: int | None) -> int:
    """Exit status of a command stopped by signal ``signum`` (None: a bare KeyboardInterrupt)."""
    return EXIT_TERMINATED if signum == signal.SIGTERM else EXIT_INTERRUPTED


def study_status(outcome: StudyOutcome) -> int:
    """Exit status of a study that wrote everything: 0, or 1 and one line when runs failed."""
    if not outcome.failed:
        return 0
    print(failed_runs_line(outcome.failed, outcome.out, outcome.listed_in, ERROR_FILE),
          file=sys.stderr)
    return EXIT_FAILED
