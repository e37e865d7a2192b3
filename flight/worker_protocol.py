"""The worker protocol: the typed messages between the fleet and a flight worker, and the worker.

Parent and workers speak in typed messages (:class:`MessageKind`, one dataclass per kind); a
worker's exception comes back as :class:`Failed` and is re-raised in the parent as its own type.
A worker owns whole stacks (a :class:`WorkerShare`), so only waypoints go out and flown samples
come back; a local worker process serves it over a pipe (:func:`worker_main`), a Ray actor is
one (:class:`flight.crews.RayCrew`).
"""

from __future__ import annotations

import enum
import os
import pickle
import signal
import sys
import traceback
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import ClassVar, Literal, NoReturn, TypeVar

from flight.vehicle import StepOrder, StepResult, VehicleSetup, VehicleStack


class MessageKind(enum.Enum):
    """What a message between the parent and a flight worker says."""

    STEP = "step"
    """Parent to worker: fly these orders."""
    STOP = "stop"
    """Parent to worker: send the solver statistics and exit."""
    READY = "ready"
    """Worker to parent: its stacks are built."""
    STEPPED = "stepped"
    """Worker to parent: the results of one step."""
    STATS = "stats"
    """Worker to parent: its stacks' solver statistics (its last message)."""
    FAILED = "failed"
    """Worker to parent: an exception ended the start or the step."""


class Message:
    """Base of the worker messages: each subclass is one :class:`MessageKind`."""

    kind: ClassVar[MessageKind]


@dataclass(frozen=True)
class Step(Message):
    """Fly ``orders`` (each for a vehicle the worker owns) through one step."""

    kind: ClassVar[MessageKind] = MessageKind.STEP
    orders: list[StepOrder]


@dataclass(frozen=True)
class Stop(Message):
    """Stop: answer with :class:`Stats`, then exit."""

    kind: ClassVar[MessageKind] = MessageKind.STOP


@dataclass(frozen=True)
class Ready(Message):
    """The worker's stacks are built (trimmed, solvers set up)."""

    kind: ClassVar[MessageKind] = MessageKind.READY


@dataclass(frozen=True)
class Stepped(Message):
    """The results of one :class:`Step`, one per order."""

    kind: ClassVar[MessageKind] = MessageKind.STEPPED
    results: list[StepResult]


@dataclass(frozen=True)
class Stats(Message):
    """Per vehicle id, the trajectory generator's counters (``VehicleStack.solver_stats``)."""

    kind: ClassVar[MessageKind] = MessageKind.STATS
    stats: dict[int, dict[str, float]]


@dataclass(frozen=True)
class Failed(Message):
    """An exception that ended a worker's start or step, of its own type and message.

    ``error``: the worker's exception (a ``RuntimeError`` naming its type when it does not
    survive pickling); ``during``: ``"start"`` or ``"step"``; ``traceback``: the worker's
    formatted traceback.
    """

    kind: ClassVar[MessageKind] = MessageKind.FAILED
    error: Exception
    during: Literal["start", "step"]
    traceback: str

    @classmethod
    def of(cls, err: Exception, during: Literal["start", "step"]) -> Failed:
        """Wrap ``err``, replaced by a ``RuntimeError`` if it does not pickle to its own type."""
        text = "".join(traceback.format_exception(err))
        try:
            same = type(pickle.loads(pickle.dumps(err))) is type(err)
        except Exception:  # any failure to pickle or rebuild it
            same = False
        sent = err if same else RuntimeError(f"{type(err).__name__}: {err}")
        return cls(sent, during, text)

    def reraise(self) -> NoReturn:
        """Raise the worker's exception here, its traceback text as the cause."""
        err = self.error
        err.add_note(f"raised in a flight worker during its {self.during}")
        raise err from WorkerTraceback(self.traceback)


class WorkerTraceback(Exception):
    """A flight worker's traceback, as text (the cause of an exception it re-raised here)."""

    def __str__(self) -> str:
        """Return the traceback text, shown under the exception it caused."""
        return f"\n{self.args[0]}" if self.args else ""


M = TypeVar("M", bound=Message)


def _expect(msg: object, expected: type[M]) -> M:
    """Return a worker's message ``msg`` as the ``expected`` kind; a :class:`Failed` re-raises.

    (Taking the received message, not the connection, keeps a worker's own ``EOFError`` apart
    from the end of a dead worker's pipe.)
    """
    if isinstance(msg, Failed):
        msg.reraise()
    if not isinstance(msg, expected):
        got = msg.kind.name if isinstance(msg, Message) else type(msg).__name__
        raise RuntimeError(f"a flight worker answered {got} where {expected.kind.name} was due")
    return msg


class WorkerShare:
    """The stacks one worker owns, answering each message of the parent with one.

    A local worker process serves it over its pipe (:func:`_serve`); on Ray it is the actor
    itself (:class:`RayCrew`), its methods the messages. Exceptions of the start or of a
    step are answered as :class:`Failed`, never raised, so they reach the parent in their own
    type over either transport.
    """

    def __init__(self, setups: list[VehicleSetup]) -> None:
        self.setups = setups
        self.stacks: dict[int, VehicleStack] = {}

    def start(self) -> Ready | Failed:
        """Build the stacks (trim, set up solvers): :class:`Ready`, or why not."""
        try:
            self.stacks = {s.vehicle_id: VehicleStack(s) for s in self.setups}
        except Exception as err:  # report construction errors to the parent
            return Failed.of(err, "start")
        return Ready()

    def step(self, msg: Step) -> Stepped | Failed:
        """Fly the orders of ``msg`` through one step: :class:`Stepped`, or why not."""
        try:
            return Stepped([self.stacks[o.vehicle_id].step(o) for o in msg.orders])
        except Exception as err:
            return Failed.of(err, "step")

    def stop(self) -> Stats:
        """Answer :class:`Stop`: the stacks' solver statistics."""
        return Stats({vid: st.solver_stats() for vid, st in self.stacks.items()})


def worker_main(fd: int) -> NoReturn:
    """Worker process: serve the setups sent first on pipe end ``fd`` (:func:`_serve`), then exit.

    :mod:`flight.worker_process` starts it. SIGINT and SIGTERM are ignored: a terminal's Ctrl-C,
    or a batch scheduler's SIGTERM to the process group, reaches every process, and it is the
    parent's to handle (it finishes, then sends :class:`Stop`); a parent that dies closes the
    pipe, which ends the worker. A finished worker exits at once, skipping the interpreter's
    teardown (some 60 ms of freeing JSBSim and CasADi objects that the parent's join would wait
    for): its answers are already in the pipe, and it writes no files.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    conn = Connection(fd)
    _serve(conn, conn.recv())
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


def _serve(conn: Connection, setups: list[VehicleSetup]) -> None:
    """Own the stacks of ``setups``; answer :class:`Step` messages until :class:`Stop`.

    Exceptions go back as :class:`Failed`; a vanished parent ends the service.
    """
    share = WorkerShare(setups)
    started = share.start()
    conn.send(started)
    if isinstance(started, Failed):
        return
    while True:
        try:
            msg: Step | Stop = conn.recv()
        except (EOFError, OSError):  # the parent is gone
            return
        if isinstance(msg, Stop):
            conn.send(share.stop())
            return
        conn.send(share.step(msg))
