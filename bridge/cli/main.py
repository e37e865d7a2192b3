"""The ``uavsearch`` command line: the top-level parser, the error handling, and COMMANDS.

Each command is a module of :mod:`bridge.cli.commands` holding its arguments, help and what it
runs (heavy modules imported inside, so ``--help`` stays fast). To add a command, write such a
module and append its ``COMMAND`` to :data:`COMMANDS`.

Errors reach the user as one line on stderr, never a traceback: a
:class:`~bridge.config.errors.InputError` (bad input, including an output folder that
cannot be used, :class:`~bridge.outputs.folder_lock.OutputFolderError`) prints ``error:
<message>`` and exits 2; a run that fails part way (:class:`~bridge.cli.commands.run.RunFailed`)
prints ``error: <what failed> (<where the finished steps are>)`` and exits 1, its run folder's
``summary.json`` keeping ``"status": "failed"`` and the error text; Ctrl-C exits 130 and
SIGTERM 143, both keeping the finished steps (:class:`~bridge.process.StopHandler`);
any other exception (a bug) prints ``error: <type>: <message>`` and exits 1. ``--debug`` or
``UAVSEARCH_DEBUG=1`` re-raises instead, with the full traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
import textwrap
from collections.abc import Sequence

from bridge.cli.commands import benchmark, bounds, experiment, export, run, validate, view
from bridge.cli.commands.command import Command
from bridge.cli.commands.run import RunFailed
from bridge.cli.exits import EXIT_FAILED, EXIT_USAGE, stopped_status
from bridge.config.scenario import InputError

DEBUG_ENV = "UAVSEARCH_DEBUG"
"""Environment variable that, set to anything but ``""`` or ``0``, shows errors' tracebacks."""

COMMANDS: list[Command] = [
    run.COMMAND, bounds.COMMAND, experiment.COMMAND, benchmark.COMMAND, validate.COMMAND,
    view.COMMAND, export.COMMAND,
]
"""Every sub-command, in the order ``--help`` lists them. Add new commands here."""


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with one sub-parser per registered command."""
    parser = argparse.ArgumentParser(
        prog="uavsearch",
        description=textwrap.fill(
            "Multi-UAV cooperative search (Yang, Minai and Polycarpou 2007): run scenarios, "
            "compute bounds. Run 'uavsearch COMMAND --help' for a command's options.",
            88,
        ),
        epilog="examples:\n  " + "\n  ".join(c.examples[0] for c in COMMANDS if c.examples)
        + "\n\n" + ERRORS_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--debug", action="store_true", help=DEBUG_HELP)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command in COMMANDS:
        examples = command.examples
        epilog = "examples:\n  " + "\n  ".join(examples) if examples else None
        p = sub.add_parser(
            command.name,
            help=command.help,
            description=textwrap.fill(command.description, 88),
            epilog=epilog,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        command.add_arguments(p)
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=DEBUG_HELP)
        p.set_defaults(_run=command.run)
    return parser


DEBUG_HELP = f"show the full traceback of an error instead of one line (or set {DEBUG_ENV}=1)"
"""Help of ``--debug``, accepted before or after the command."""

ERRORS_HELP = textwrap.fill(
    "errors: one line on stderr, 'error: <what failed> (<where the finished steps are>)'; "
    "exit status 2 for bad input (scenario, arguments, or an output folder that holds another "
    "run, is locked by a running one, or cannot be written), 1 for a run that failed (its run "
    "folder keeps the finished steps and summary.json status \"failed\" with the error) or for "
    "an experiment or benchmark some of whose runs failed (the others done, the tables "
    "written), 130 for Ctrl-C and 143 for SIGTERM (the finished steps kept, status "
    "\"interrupted\"). "
    f"--debug or {DEBUG_ENV}=1 re-raises with the full traceback.",
    88,
)
"""The top-level help's paragraph on errors and exit statuses."""


def debugging(args: argparse.Namespace) -> bool:
    """Whether errors should re-raise with their traceback (``--debug`` or ``UAVSEARCH_DEBUG``)."""
    return bool(getattr(args, "debug", False)) or os.environ.get(DEBUG_ENV, "") not in ("", "0")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``uavsearch`` console script; return the exit status."""
    from bridge.process import StopHandler

    args = build_parser().parse_args(argv)
    stop = StopHandler()  # SIGTERM stops as Ctrl-C does; a second signal cannot cut it short
    try:
        with stop:
            status: int = args._run(args)
    except BrokenPipeError:  # output piped into e.g. `head`, which closed it: not an error
        sys.stdout = open(os.devnull, "w")  # the Python docs recipe for a closed pipe
        return 0
    except KeyboardInterrupt:  # Ctrl-C outside a run (a run reports its own folder)
        if debugging(args):
            raise
        print("interrupted", file=sys.stderr)
        return stopped_status(stop.signum)
    except Exception as err:
        if debugging(args):
            raise
        if isinstance(err, InputError):
            print(f"error: {err}", file=sys.stderr)
            return EXIT_USAGE
        if isinstance(err, RunFailed):
            print(f"error: {err}", file=sys.stderr)
        else:
            print(f"error: {type(err).__name__}: {err} (rerun with --debug for the traceback)",
                  file=sys.stderr)
        return EXIT_FAILED
    return status


if __name__ == "__main__":
    sys.exit(main())
