"""The team's flight stacks, stepped in this process or spread over workers.

:class:`Fleet` steps every vehicle's :class:`~flight.vehicle.VehicleStack`, in this process or
spread over workers: local worker processes, or Ray actors (``executor="ray"``,
:class:`~flight.crews.RayCrew`). Each worker owns whole stacks, so only waypoints go out and
flown samples come back (:mod:`flight.worker_protocol`).
"""

from __future__ import annotations

from typing import Literal, get_args

from flight.crews import Crew, ProcessCrew, RayCrew
from flight.vehicle import StepOrder, StepResult, VehicleSetup, VehicleStack

Executor = Literal["local", "ray"]
"""Where a fleet's workers fly their shares: local processes, or Ray actors."""
EXECUTORS: tuple[Executor, ...] = get_args(Executor)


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
        worker's error) answers that step first, within :data:`flight.crews.STOP_TIMEOUT_S` in
        all, after which it is ended without its statistics.
        """
        if self._crew is not None:
            crew, self._crew = self._crew, None
            self._final_stats.update(crew.stop())


def _start_crew(groups: list[list[VehicleSetup]], executor: Executor) -> Crew:
    """Start one worker per group on ``executor`` (Ray imported only when asked for)."""
    return RayCrew(groups) if executor == "ray" else ProcessCrew(groups)
