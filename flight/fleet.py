"""The team's flight stacks: per vehicle one JSBSim aircraft, its autopilot and its generator.

A :class:`VehicleStack` is the stateful lower level of the paper's Fig. 1 for one vehicle: each
planner step it turns timed waypoints into a reference (the CasADi generator, receding horizon,
warm-started) and flies the aircraft along it until the step's end (JSBSim under the
autopilot). :class:`Fleet` steps all stacks, in this process or spread over workers: local
worker processes, or Ray actors (``executor="ray"``, :class:`RayCrew`). Each worker owns
whole stacks (a :class:`WorkerShare`), so only waypoints go out and flown samples come back.
Parent and workers speak in typed messages (:class:`MessageKind`, one dataclass per kind); a
worker's exception comes back as :class:`Failed` and is re-raised in the parent as its own type.
"""

from __future__ import annotations

import contextlib
import enum
import math
import os
import pickle
import signal
import sys
import threading
import time
import traceback
from collections.abc import Iterator
from dataclasses import dataclass
from multiprocessing.connection import Connection, Pipe
from typing import TYPE_CHECKING, Any, ClassVar, Literal, NoReturn, Protocol, TypeVar, get_args

import numpy as np
from numpy.typing import NDArray

from flight.envelope import Envelope, TrimRange
from flight.reference import Reference, TimedWaypoints

if TYPE_CHECKING:
    from flight.guidance import Authority, FlownTrack
    from flight.trajectory import TrajectorySettings

FT = 0.3048
"""Metres per foot."""

TURBULENCE_SEVERITY = {"light": 3, "moderate": 4, "severe": 6}
"""MIL-F-8785C probability-of-exceedance index JSBSim uses for each turbulence level."""


@dataclass(frozen=True)
class Wind:
    """Steady wind (m/s, direction blown from, rad clockwise from north) and turbulence level.

    ``planned``: whether the trajectory generator knows the steady wind (else it plans in still
    air and only the autopilot's path following absorbs the drift).
    """

    speed_mps: float
    from_rad: float
    turbulence: str = "none"
    planned: bool = True


@dataclass(frozen=True)
class VehicleSetup:
    """What a worker needs to build one vehicle's stack (picklable).

    ``start``: ``(east, north, up)`` m and ``heading`` rad of the trimmed start, at
    ``airspeed_mps``. ``origin``: ``(lat deg, lon deg, alt m)`` of the local frame.
    ``keep_in``: the rectangle (m) the trajectory generator keeps its references in.
    ``trim_range`` and ``authority``: the model's, measured once by the caller (a worker
    process would otherwise measure them again); ``trajectory``: the generator's settings.
    """

    vehicle_id: int
    model: str
    aircraft_dir: str | None
    envelope: Envelope
    origin: tuple[float, float, float]
    start: tuple[float, float, float]
    heading_rad: float
    airspeed_mps: float
    trim_range: TrimRange
    authority: Authority
    trajectory: TrajectorySettings
    wind: Wind | None = None
    rate_hz: float = 120.0
    keep_in: tuple[float, float, float, float] | None = None


Fault = Literal["engine", "guidance"]


@dataclass(frozen=True)
class StepOrder:
    """One vehicle's order for one step: reach ``waypoints`` and fly until ``t_end`` s.

    ``faults``: failures switched on at the start of this step (they stay on).
    """

    vehicle_id: int
    waypoints: TimedWaypoints
    t_end: float
    up: float
    faults: tuple[Fault, ...] = ()


@dataclass(frozen=True)
class StepResult:
    """What one vehicle did in one step (SI units, ENU m, rad).

    ``flown``: samples ``t, east, north, up, heading, bank, airspeed, load_factor`` (k,) of the
    step (first sample at the step's start). ``reference``: the reference used, cut to the step.
    ``report``: the step's ``flight.checks.track_report`` fields (empty for a one-sample step).
    ``lost``: ``(reason, time_s)`` or None; ``lost_detail``: the loss check's figures (e.g. the
    angle of attack against the stall limit), empty if not lost.
    """

    vehicle_id: int
    flown: dict[str, NDArray[np.float64]]
    reference: dict[str, NDArray[np.float64]]
    fallback: bool
    fallback_reason: str
    solve_time_s: float
    fly_time_s: float
    report: dict[str, float]
    lost: tuple[str, float] | None
    lost_detail: str = ""


class VehicleStack:
    """Aircraft + autopilot + trajectory generator of one vehicle."""

    def __init__(self, setup: VehicleSetup) -> None:
        from flight.aircraft import Aircraft
        from flight.frame import LocalFrame
        from flight.guidance import Autopilot, AutopilotGains
        from flight.trajectory import TrajectoryGenerator

        self.setup = setup
        frame = LocalFrame(*setup.origin)
        self.aircraft = Aircraft(
            setup.model, frame, aircraft_dir=setup.aircraft_dir, rate_hz=setup.rate_hz,
            envelope=setup.envelope, trim_range=setup.trim_range,
        )
        e, n, u = setup.start
        self.aircraft.trim(e, n, u, setup.heading_rad, setup.airspeed_mps)
        if setup.wind is not None:
            set_wind(self.aircraft.fdm, setup.wind)
        gains = AutopilotGains.derive(
            setup.envelope, setup.authority, max(self.aircraft.trim_controls.throttle, 0.1)
        )
        self.autopilot = Autopilot(self.aircraft, setup.envelope, gains=gains)
        self.generator = TrajectoryGenerator(
            setup.envelope, setup.trajectory,
            wind_en=(wind_vector(setup.wind) if setup.wind is not None and setup.wind.planned
                     else (0.0, 0.0)),
            keep_in=setup.keep_in,
        )
        self.faults: set[str] = set()
        self.lost: tuple[str, float] | None = None
        self.lost_detail = ""
        self._last = self.aircraft.state

    def step(self, order: StepOrder) -> StepResult:
        """Plan the reference, fly it until ``order.t_end``; a lost aircraft flies no more."""
        for fault in order.faults:
            if fault not in self.faults:
                self.faults.add(fault)
                if fault == "engine":
                    cut_engines(self.aircraft.fdm)
        st = self._last
        t0 = st.time
        bank = float(st.roll)
        solve_start = time.perf_counter()
        if "guidance" in self.faults:
            ref = hold_heading(t0, order.t_end, st.east, st.north, order.up, st.heading,
                               st.airspeed)
            fallback, reason = False, ""
        else:
            ref = self.generator.plan(
                t0, st.east, st.north, st.heading, bank, st.airspeed, order.waypoints,
                up=order.up,
            )
            info = self.generator.last
            fallback = bool(ref.fallback)
            reason = info.reason if info is not None else ""
        solve_s = time.perf_counter() - solve_start
        fly_start = time.perf_counter()
        track = self.autopilot.fly(ref, order.t_end)
        fly_s = time.perf_counter() - fly_start
        status = self.aircraft.lost
        if status is not None:
            self.lost = (status.reason, float(status.time_s))
            self.lost_detail = status.detail
        else:
            self._last = self.aircraft.state
        flown = {k: np.asarray(getattr(track, k), dtype=np.float64)
                 for k in ("t", "east", "north", "up", "heading", "bank", "airspeed",
                           "load_factor")}
        report = _track_report(track, ref, self.setup.envelope) if flown["t"].size > 1 else {}
        return StepResult(
            vehicle_id=self.setup.vehicle_id,
            flown=flown,
            reference=_cut(ref, t0, order.t_end),
            fallback=fallback,
            fallback_reason=reason,
            solve_time_s=solve_s,
            fly_time_s=fly_s,
            report=report,
            lost=self.lost,
            lost_detail=self.lost_detail,
        )

    def solver_stats(self) -> dict[str, float]:
        """Return the generator's counters and solve-time figures."""
        return self.generator.stats.summary()


def _track_report(track: FlownTrack, ref: Reference, envelope: Envelope) -> dict[str, float]:
    """``flight.checks.track_report`` of a flown step as a plain dict of its numeric fields."""
    from flight.checks import track_report

    return {k: float(v) for k, v in vars(track_report(track, ref, envelope)).items()}


def _cut(ref: Reference, t0: float, t1: float) -> dict[str, NDArray[np.float64]]:
    """Cut a reference to its samples with ``t0 <= t <= t1``."""
    keep = (ref.t >= t0 - 1e-9) & (ref.t <= t1 + 1e-9)
    return {k: np.asarray(getattr(ref, k))[keep]
            for k in ("t", "east", "north", "up", "heading", "bank", "airspeed")}


def hold_heading(
    t0: float, t1: float, east: float, north: float, up: float, heading: float, airspeed: float
) -> Reference:
    """Make a straight, level reference along ``heading`` (rad) at ``airspeed`` (m/s), t0 to t1.

    What a vehicle whose guidance has failed flies: it ignores its waypoints.
    """
    t = np.linspace(t0, max(t1, t0 + 1e-3), 21)
    d = airspeed * (t - t0)
    return Reference(
        t=t, east=east + d * math.sin(heading), north=north + d * math.cos(heading),
        up=np.full(t.size, up), heading=np.full(t.size, heading % (2 * math.pi)),
        bank=np.zeros(t.size), airspeed=np.full(t.size, airspeed), fallback=False,
    )


def wind_vector(wind: Wind) -> tuple[float, float]:
    """Velocity ``(east, north)`` m/s of the air mass of a steady wind blowing from ``from_rad``."""
    return (-wind.speed_mps * math.sin(wind.from_rad), -wind.speed_mps * math.cos(wind.from_rad))


def set_wind(fdm: Any, wind: Wind) -> None:
    """Steady wind (and turbulence) through JSBSim's atmosphere properties.

    JSBSim's ``atmosphere/wind-north-fps``/``wind-east-fps`` give the velocity the air moves
    *to*; a wind from ``from_rad`` blows towards ``from_rad + pi``.
    """
    v = wind.speed_mps / FT
    w_e, w_n = wind_vector(wind)
    fdm["atmosphere/wind-north-fps"] = w_n / FT
    fdm["atmosphere/wind-east-fps"] = w_e / FT
    fdm["atmosphere/wind-down-fps"] = 0.0
    if wind.turbulence != "none":
        fdm["atmosphere/turb-type"] = 3  # MIL-F-8785C / Tustin (ttMilspec)
        fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = max(v, 1.0)
        fdm["atmosphere/turbulence/milspec/severity"] = TURBULENCE_SEVERITY[wind.turbulence]


def cut_engines(fdm: Any) -> None:
    """Induced engine failure: empty every fuel tank, so all engines (piston or turbine) starve.

    (The c172x's mixture command is overridden by its own FCS; fuel starvation works for every
    engine type JSBSim models.)
    """
    pm = fdm.get_property_manager()
    i = 0
    while pm.hasNode(f"propulsion/tank[{i}]/contents-lbs"):
        fdm[f"propulsion/tank[{i}]/contents-lbs"] = 0.0
        i += 1
    if pm.hasNode("propulsion/magneto_cmd"):
        fdm["propulsion/magneto_cmd"] = 0


# ----- the team of stacks, in process or in workers ---------------------------------------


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


Executor = Literal["local", "ray"]
"""Where a fleet's workers fly their shares: local processes, or Ray actors."""
EXECUTORS: tuple[Executor, ...] = get_args(Executor)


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


class Fleet:
    """All vehicles' stacks; ``workers > 1`` spreads them over that many processes.

    The calling process is one of the ``workers``: it flies its own share of the vehicles
    (``n // workers``, the smallest) between sending the others their orders and collecting
    their results (15 vehicles on 2: the parent flies 7, one worker flies 8), so one fewer
    process pays the start-up (imports, models, solver build); the caller's planning between
    steps runs while the workers wait (about 2 ms a step). ``executor``: the other workers are
    local processes (``"local"``) or Ray actors (``"ray"``, one CPU each, in the Ray
    session the caller has started); the shares, and so the flights, are the same.
    """

    def __init__(
        self, setups: list[VehicleSetup], workers: int = 1, executor: Executor = "local"
    ) -> None:
        if executor not in EXECUTORS:
            raise ValueError(f"executor = {executor!r}: expected one of {EXECUTORS}")
        self.workers = max(1, min(workers, len(setups)))
        self.executor = executor
        self._stacks: dict[int, VehicleStack] = {}
        self._crew: Crew | None = None
        self._owner: dict[int, int] = {}
        self._final_stats: dict[int, dict[str, float]] = {}
        if self.workers == 1:
            self._stacks = {s.vehicle_id: VehicleStack(s) for s in setups}
            return
        groups = [setups[k :: self.workers] for k in range(self.workers)]
        own = groups.pop()  # the smallest group stays here (the slices are largest first)
        self._owner = {s.vehicle_id: k for k, group in enumerate(groups) for s in group}
        self._crew = _start_crew(groups, executor)
        try:
            self._stacks = {s.vehicle_id: VehicleStack(s) for s in own}  # while workers start
            self._crew.ready()  # a worker's exception is re-raised as its own type
        except BaseException:  # a failed start or Ctrl-C: leave no worker behind
            self.close()
            raise

    @property
    def shares(self) -> tuple[int, ...]:
        """Vehicles flown by each process: this one first, then each worker."""
        counts = [0] * (self.workers - 1)
        for k in self._owner.values():
            counts[k] += 1
        return (len(self._stacks), *counts)

    def step(self, orders: list[StepOrder]) -> dict[int, StepResult]:
        """Fly every ordered vehicle through one step; results keyed by vehicle id."""
        if self._crew is None:
            return {o.vehicle_id: self._stacks[o.vehicle_id].step(o) for o in orders}
        per: list[list[StepOrder]] = [[] for _ in range(self.workers - 1)]
        here: list[StepOrder] = []
        for o in orders:
            if o.vehicle_id in self._stacks:
                here.append(o)
            else:
                per[self._owner[o.vehicle_id]].append(o)
        self._crew.send(per)
        # fly this process's own share while the workers fly theirs
        out: dict[int, StepResult] = {o.vehicle_id: self._stacks[o.vehicle_id].step(o)
                                      for o in here}  # fmt: skip
        for r in self._crew.collect():
            out[r.vehicle_id] = r
        return out

    def solver_stats(self) -> dict[int, dict[str, float]]:
        """Per vehicle, the trajectory generator's counters (collected when workers stop).

        This process's stacks are read live; the workers', from what :meth:`close` collected
        (absent before then).
        """
        out = dict(self._final_stats)
        out.update({vid: st.solver_stats() for vid, st in self._stacks.items()})
        return out

    def close(self) -> None:
        """Stop the workers (collecting their solver statistics); safe after an interrupt.

        A worker still flying a step the parent stopped waiting for (Ctrl-C, or another
        worker's error) answers that step first, within :data:`STOP_TIMEOUT_S` in all, after
        which it is ended without its statistics.
        """
        if self._crew is not None:
            crew, self._crew = self._crew, None
            self._final_stats.update(crew.stop())


def _start_crew(groups: list[list[VehicleSetup]], executor: Executor) -> Crew:
    """Start one worker per group on ``executor`` (Ray imported only when asked for)."""
    return RayCrew(groups) if executor == "ray" else ProcessCrew(groups)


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
