"""The crews that fly a fleet's other shares: local worker processes, or Ray actors.

Both speak the typed messages of :mod:`flight.worker_protocol` to one :class:`WorkerShare` per
worker: a :class:`ProcessCrew` over pipes to fresh interpreters (:mod:`flight.worker_process`),
a :class:`RayCrew` by calling the actors' methods.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Iterator
from multiprocessing.connection import Connection, Pipe
from typing import TYPE_CHECKING, Any, Protocol

from flight.worker_protocol import Ready, Stats, Step, Stepped, Stop, WorkerShare, _expect

if TYPE_CHECKING:
    from flight.vehicle import StepOrder, StepResult, VehicleSetup


class Crew(Protocol):
    """The workers flying every share but the calling process's own, worker ``k`` group ``k``."""

    def ready(self) -> None:
        """Wait until every worker has built its stacks; a worker's exception re-raises here."""

    def send(self, batches: list[list[StepOrder]]) -> None:
        """Give worker ``k`` the orders ``batches[k]`` of one step (answered by :meth:`collect`)."""

    def collect(self) -> list[StepResult]:
        """Wait for the results of the step sent last, worker by worker."""

    def stop(self) -> dict[int, dict[str, float]]:
        """Stop every worker; return the solver statistics of those that answered in time."""



class ProcessCrew:
    """Workers in local processes, each serving a :class:`WorkerShare` over a pipe.

    Each is a fresh interpreter importing only the flight package
    (:mod:`flight.worker_process`), sent its vehicles' setups as its first message.
    """

    def __init__(self, groups: list[list[VehicleSetup]]) -> None:
        from flight.worker_process import WorkerProcess

        self._conns: list[Connection] = []
        self._procs: list[WorkerProcess] = []
        with _sigint_ignored():  # children inherit SIG_IGN from their start on
            for group in groups:
                parent, child = Pipe()
                self._procs.append(WorkerProcess(child))
                self._conns.append(parent)
                parent.send(group)

    def ready(self) -> None:
        """Wait for every worker's :class:`Ready`; a dead worker is a ``RuntimeError``."""
        for conn, proc in zip(self._conns, self._procs, strict=True):
            try:
                msg = conn.recv()
            except EOFError:  # died before it could say why (e.g. killed, or a bad import)
                proc.join(timeout=5)
                raise RuntimeError(
                    f"a flight worker exited while starting (exit code {proc.exitcode})"
                ) from None
            _expect(msg, Ready)

    def send(self, batches: list[list[StepOrder]]) -> None:
        """Send worker ``k`` the :class:`Step` of ``batches[k]``."""
        for conn, batch in zip(self._conns, batches, strict=True):
            conn.send(Step(batch))

    def collect(self) -> list[StepResult]:
        """Receive every worker's :class:`Stepped` (a :class:`Failed` re-raises)."""
        return [r for conn in self._conns for r in _expect(conn.recv(), Stepped).results]

    def stop(self) -> dict[int, dict[str, float]]:
        """Send :class:`Stop`, drain step answers until the :class:`Stats`, end the processes.

        A worker still flying a step answers that step first; after :data:`STOP_TIMEOUT_S`
        it is killed.
        """
        stats: dict[int, dict[str, float]] = {}
        for conn in self._conns:
            try:
                conn.send(Stop())
            except (OSError, BrokenPipeError):
                pass
        deadline = time.monotonic() + STOP_TIMEOUT_S
        for conn in self._conns:
            try:
                while conn.poll(max(0.0, deadline - time.monotonic())):
                    msg = conn.recv()
                    if isinstance(msg, Stats):
                        stats.update(msg.stats)
                        break
            except (EOFError, OSError):
                pass
            conn.close()
        for proc in self._procs:
            proc.join(timeout=max(0.1, deadline - time.monotonic()))
            if proc.is_alive():
                proc.kill()
                proc.join(timeout=5)
        self._conns, self._procs = [], []
        return stats


class RayCrew:
    """Workers as Ray actors (one CPU each), actor ``k`` a :class:`WorkerShare` of group ``k``.

    The actor is the object a local worker process serves over its pipe, so it answers with
    the same typed messages: a worker's exception comes back as :class:`Failed` and is
    re-raised here as its own type, with the same note and traceback as from a process (never
    as a ``RayTaskError``); an actor that dies (killed, or a crash in native code) surfaces as
    Ray's ``RayActorError``. Ray is imported here only and must be running already: the caller
    owns the session. Ray's raylet starts actor processes in process groups of their own, so a
    terminal's Ctrl-C or a SIGTERM to the run's process group does not reach them; the parent
    handles it, then stops them (:meth:`stop`).
    """

    def __init__(self, groups: list[list[VehicleSetup]]) -> None:
        import ray

        if not ray.is_initialized():
            raise RuntimeError(
                "Fleet(executor='ray') needs a running Ray session: call ray.init() first"
            )
        cpus = ray.cluster_resources().get("CPU", 0.0)
        if cpus < len(groups):  # the actors would wait for CPUs forever
            raise RuntimeError(
                f"{len(groups)} Ray actors of one CPU each do not fit the Ray session's "
                f"{cpus:g} CPUs: start Ray with more, or fly on fewer workers"
            )
        self._ray = ray
        actor = ray.remote(num_cpus=1)(WorkerShare)
        self._actors: list[Any] = [actor.remote(group) for group in groups]
        self._starting = [a.start.remote() for a in self._actors]  # built while the parent builds
        self._stepping: list[Any] = []

    def ready(self) -> None:
        """Wait for every actor's :class:`Ready` (a :class:`Failed` re-raises)."""
        for msg in self._ray.get(self._starting):
            _expect(msg, Ready)

    def send(self, batches: list[list[StepOrder]]) -> None:
        """Ask actor ``k`` to fly the :class:`Step` of ``batches[k]`` (it starts at once)."""
        self._stepping = [a.step.remote(Step(batch))
                          for a, batch in zip(self._actors, batches, strict=True)]  # fmt: skip

    def collect(self) -> list[StepResult]:
        """Wait for every actor's :class:`Stepped` (a :class:`Failed` re-raises)."""
        answers, self._stepping = self._ray.get(self._stepping), []
        return [r for msg in answers for r in _expect(msg, Stepped).results]

    def stop(self) -> dict[int, dict[str, float]]:
        """Ask every actor for its :class:`Stats`, then kill the actors.

        An actor's calls run in order, so one still flying a step the parent stopped waiting
        for answers that step first; an actor not answering within :data:`STOP_TIMEOUT_S`, or
        dead, gives no statistics.
        """
        ray = self._ray
        stats: dict[int, dict[str, float]] = {}
        try:
            asked = [a.stop.remote() for a in self._actors]
            done, _ = ray.wait(asked, num_returns=len(asked), timeout=STOP_TIMEOUT_S)
            for ref in done:
                try:
                    stats.update(_expect(ray.get(ref), Stats).stats)
                except ray.exceptions.RayActorError:  # died: its statistics are lost
                    pass
        finally:
            for a in self._actors:
                ray.kill(a)
            self._actors, self._stepping = [], []
        return stats


STOP_TIMEOUT_S = 30.0
"""How long :meth:`Fleet.close` waits for workers to finish a step in flight and stop, s."""


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Ignore SIGINT inside the block (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
