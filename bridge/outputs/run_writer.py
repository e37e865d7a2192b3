"""Writing a run folder as the search goes, for grid-only and flown runs alike.

A :class:`RunWriter` takes every :class:`~planner.simulation.StepEvent` of a search
(:meth:`~RunWriter.on_step`: the ``metrics.csv`` and ``paths.csv`` rows flushed, the final map,
``communication.csv``, the targets sensed from the step's scans, the progress bar), and
:meth:`~RunWriter.run` is the one stop handling: however the search ends (done, all lost,
Ctrl-C or SIGTERM, an error) the end-of-run outputs are written for the finished steps, then
the exception, if any, carries on (a stop whose KeyboardInterrupt a native call turned into
another error is raised as KeyboardInterrupt, see :mod:`bridge.process`).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from bridge.outputs.communication import CommLog
from bridge.outputs.run_folder import Output, RunFolder
from bridge.outputs.targets import write_targets
from bridge.process import raise_if_stopping, stopped_by_signal
from planner.simulation import StepEvent
from planner.targets import TargetTracker
from planner.viability import Area

StepHook = Callable[[int], None]
"""Called with each finished step number after its rows are written (tests use it to stop)."""


class RunWriter:
    """The per-step writer and the stop handling of one run folder (grid-only or flown).

    ``area``: the searched grid; ``tracker``/``sense_rng``: the targets, sensed from each step's
    scans; ``loss_schedule``: ``{vehicle id: step}`` listed in the summary's ``lost_vehicles`` as
    each loss is reached (None: not listed, a flown run's losses are in its ``flight`` section);
    ``bar``: a tqdm progress bar or None; ``hook``: called with each step number once its rows are
    written.
    """

    def __init__(
        self,
        folder: RunFolder,
        area: Area,
        *,
        communication: bool,
        sense_rng: np.random.Generator,
        tracker: TargetTracker | None = None,
        loss_schedule: dict[int, int] | None = None,
        bar: Any = None,
        hook: StepHook | None = None,
    ) -> None:
        self.folder, self.tracker, self.sense_rng = folder, tracker, sense_rng
        self.loss_schedule, self.bar, self.hook = loss_schedule, bar, hook
        self.communication = communication
        self.n_cells = area.n_cells
        self.comm_log = CommLog(folder.path, (area.lx, area.ly))
        if loss_schedule is not None:
            folder.extra["lost_vehicles"] = {}

    def on_step(self, ev: StepEvent) -> None:
        """Write the step's rows, map, messages and targets; then honour a stop asked for."""
        folder = self.folder
        if ev.comms is not None:
            self.comm_log.add(ev.step, ev.certainty, ev.comms, *self.comm_log.scans(ev.counts))
        m = ev.metrics
        folder.record_step(
            ev.step, total_uncertainty=m.total_uncertainty, certainty=m.certainty,
            fully_searched_cells=m.fully_searched, n_cells=self.n_cells,
            vehicle_ids=ev.state.ids, x=ev.x, y=ev.y, heading=ev.o, alive=ev.alive, pos=m.pos,
        )
        folder.set_final_map(ev.z)
        if self.loss_schedule is not None:
            for vid in ev.lost:  # lost at the start of its scheduled step
                folder.extra["lost_vehicles"][str(vid)] = self.loss_schedule[vid]
        if self.tracker is not None:  # targets are sensed from the step's scans
            self.tracker.observe(ev.counts, ev.step, self.sense_rng)
        if self.bar is not None and ev.step > 0:
            self.bar.update(1)
            self.bar.set_postfix(certainty=f"{ev.certainty:.3f}", live=m.n_alive, refresh=False)
        if self.hook is not None:
            self.hook(ev.step)
        if not folder.all_lost:  # all lost: the run ends here anyway
            raise_if_stopping()  # a stop whose KeyboardInterrupt a solver swallowed

    def outputs(
        self, extra: list[Output] | None = None, plot: Callable[[Path], None] | None = None
    ) -> list[Output]:
        """List the end-of-run outputs: ``communication.csv``, targets, ``extra``, the plots."""
        done: list[Output] = [("communication", self._close_communication)]
        tracker = self.tracker
        if tracker is not None:
            done.append(("targets", lambda: self.folder.extra.update(
                targets=write_targets(self.folder.path, tracker))))
        done += extra or []
        if plot is not None:
            done.append(("plots", lambda: plot(self.folder.path)))
        return done

    def run(
        self, body: Callable[[], None], outputs: Callable[[bool], list[Output]]
    ) -> dict[str, Any]:
        """Run ``body`` (the search), then close the folder; return the summary.

        ``outputs(partial)``: the end-of-run outputs, ``partial`` when the search raised. On any
        exception the folder is stopped with them and the exception carries on.
        """
        try:
            body()
        except BaseException as err:
            self._close_bar()
            self.folder.stop(err, outputs(True))
            if not isinstance(err, KeyboardInterrupt) and stopped_by_signal(err):
                raise KeyboardInterrupt from err  # the stop, as a native call passed it on
            raise
        self._close_bar()
        return self.folder.close(self.folder.end_status, outputs=outputs(False))

    def _close_communication(self) -> None:
        """Close ``communication.csv``; with ``[communication]`` its summary goes in the summary."""
        self.comm_log.close()
        if self.communication:
            self.folder.extra["communication"] = self.comm_log.summary()

    def _close_bar(self) -> None:
        if self.bar is not None:
            self.bar.close()
