"""Start a local flight worker: a fresh interpreter that imports the flight package and no more.

:class:`flight.crews.ProcessCrew` starts its workers as :class:`WorkerProcess`, not with
multiprocessing's "spawn" start method: a spawned child first re-imports the parent's
``__main__`` (the ``uavsearch`` console script or a benchmark, and through it the bridge, the
planner, pydantic) and spawn starts a resource-tracker process besides, about 0.2 s on the
critical path of every flown run's start for modules a worker never uses. Plain ``fork`` is no
option (the parent's CasADi and torch threads make it unsafe), nor is a fork server (its
children re-import ``__main__`` too, unless the server itself imports it). The child runs
:data:`BOOT`: it takes the parent's ``sys.path`` (and inherits its working directory and
environment), then :func:`flight.worker_protocol.worker_main` serves its end of the pipe. It
starts with SIGINT as the parent has it (:class:`~flight.crews.ProcessCrew` starts it with
SIGINT ignored).
"""

from __future__ import annotations

import contextlib
import subprocess
import sys
from multiprocessing.connection import Connection

BOOT = (
    "import sys; sys.path[:] = sys.argv[2:]; "
    "from flight.worker_protocol import worker_main; worker_main(int(sys.argv[1]))"
)
"""The child's program: take the parent's ``sys.path`` (argv), then serve its pipe end."""


class WorkerProcess:
    """A worker process serving the pipe end ``conn`` (closed here once the child holds it).

    The parts of ``multiprocessing.Process`` the crew uses: :meth:`is_alive`, :meth:`join`,
    :attr:`exitcode` (negative: the signal that ended it) and :meth:`kill`.
    """

    def __init__(self, conn: Connection) -> None:
        fd = conn.fileno()
        self._popen = subprocess.Popen(
            [sys.executable, "-c", BOOT, str(fd), *sys.path],
            stdin=subprocess.DEVNULL, pass_fds=(fd,),
        )
        conn.close()  # the parent keeps only its own end, so a dead worker reads as EOF
        self.pid = self._popen.pid

    def is_alive(self) -> bool:
        """Whether the worker is still running."""
        return self._popen.poll() is None

    def join(self, timeout: float | None = None) -> None:
        """Wait up to ``timeout`` s (None: for ever) for the worker to exit."""
        with contextlib.suppress(subprocess.TimeoutExpired):
            self._popen.wait(timeout)

    @property
    def exitcode(self) -> int | None:
        """The worker's exit code (negative: ended by that signal), None while it runs."""
        return self._popen.poll()

    def kill(self) -> None:
        """End the worker with SIGKILL (it ignores SIGTERM, which is the parent's to handle)."""
        if self.is_alive():
            self._popen.kill()
