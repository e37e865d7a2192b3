"""The ``uavsearch`` command line: argument parsing and one-line messages, nothing else."""
