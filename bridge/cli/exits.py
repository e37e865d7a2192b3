"""Exit statuses of ``uavsearch``: 0 done, 1 failed, 2 bad input, 130 interrupted."""

EXIT_USAGE = 2
"""Exit status for a bad scenario or bad arguments (argparse uses 2 as well)."""

EXIT_FAILED = 1
"""Exit status for a run that failed part way (or any unexpected error)."""

EXIT_INTERRUPTED = 130
"""Exit status after Ctrl-C (128 + SIGINT), the shell convention."""
