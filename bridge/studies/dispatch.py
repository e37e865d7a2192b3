"""Running a study's runs on local processes or Ray, yielding each summary as it finishes.

Executors: local processes (``concurrent.futures.ProcessPoolExecutor``; one worker runs in this
process), or Ray (the optional ``ray`` extra, imported only then; an address joins a cluster,
otherwise a local one is started). A worker process that dies, or a run Ray cannot deliver, is
recorded failed for the run it held (:func:`bridge.studies.study_run.record_failure`).
Experiments and the benchmark share this machinery.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Generator, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import AbstractContextManager, contextmanager
from pathlib import Path
from typing import Any

from bridge.studies.experiment_spec import ExperimentError, RunSpec
from bridge.studies.study_run import execute_run, record_failure
from flight.fleet import EXECUTORS

Progress = Callable[[int, int, str], AbstractContextManager[Callable[[], None]]]
"""Opens a progress display for ``(runs in all, runs already done, label)``, yielding the
function called once per finished run. Studies print nothing themselves: the command line
passes one that draws a progress bar."""


@contextmanager
def no_progress(total: int, done: int, label: str) -> Iterator[Callable[[], None]]:
    """Show no progress (the default of library callers and tests)."""
    yield lambda: None


def _run_local(
    runs: list[RunSpec], out_dir: Path, workers: int, progress: Callable[[], None]
) -> Iterator[dict[str, Any]]:
    """Yield summaries as runs finish, on ``workers`` local processes (1: this process).

    A worker process that dies (a crash in native code, the OOM killer) breaks its pool: the
    runs it held are run again one at a time, each in a pool of its own, so only the run that
    kills its worker is recorded failed, and the rest go on in a fresh pool.
    """
    if workers == 1:
        for run in runs:
            yield execute_run(run, str(out_dir))
            progress()
        return
    queue = deque(runs)
    while queue:
        caught = yield from _pool_pass(queue, out_dir, workers, progress)
        for run in caught:
            yield from _pool_pass(deque([run]), out_dir, 1, progress)


def _pool_pass(
    queue: deque[RunSpec], out_dir: Path, workers: int, progress: Callable[[], None]
) -> Generator[dict[str, Any], None, list[RunSpec]]:
    """Run ``queue`` on one process pool until it is empty or the pool breaks.

    At most ``workers`` runs are handed to the pool at a time, so a break catches only those.
    Returns the runs caught by a break of a pool of several workers (unknown which killed it);
    in a pool of one, the run is the one that broke it and is recorded failed.
    """
    with ProcessPoolExecutor(max_workers=workers) as pool:
        running: dict[Future[dict[str, Any]], RunSpec] = {}
        caught: list[RunSpec] = []
        try:
            while running or (queue and not caught):
                while queue and not caught and len(running) < workers:
                    run = queue.popleft()
                    running[pool.submit(execute_run, run, str(out_dir))] = run
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for fut in done:
                    run = running.pop(fut)
                    try:
                        summary = fut.result()
                    except BrokenProcessPool as err:
                        if workers > 1:
                            caught.append(run)
                            continue
                        summary = record_failure(run, out_dir, err)
                    except Exception as err:  # outside the run: e.g. it could not be sent
                        summary = record_failure(run, out_dir, err)
                    yield summary
                    progress()
        finally:
            for fut in running:
                fut.cancel()
    return caught


def _run_ray(
    runs: list[RunSpec],
    out_dir: Path,
    address: str | None,
    workers: int,
    progress: Callable[[], None],
) -> Iterator[dict[str, Any]]:
    """Yield summaries as runs finish on Ray (a local cluster unless ``address`` is given).

    A run Ray cannot deliver (its worker died, its node was lost) is recorded failed.
    """
    from bridge.runners.executors import ray_session

    with ray_session(workers, address, missing=ExperimentError) as ray:
        remote = ray.remote(num_cpus=1)(execute_run)
        of = {remote.remote(run, str(out_dir)): run for run in runs}
        pending = list(of)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                try:
                    summary = ray.get(ref)
                except Exception as err:
                    summary = record_failure(of[ref], out_dir, err)
                yield summary
                progress()


def dispatch(
    runs: list[RunSpec],
    out_dir: Path,
    executor: str,
    workers: int,
    address: str | None,
    progress: Callable[[], None],
) -> Iterator[dict[str, Any]]:
    """Run ``runs`` on ``executor`` ("local" or "ray"), yielding each summary as it finishes.

    Each run's folder is written atomically by :func:`execute_run`, so an interrupted study
    keeps exactly its finished runs; experiments and the benchmark share this machinery.
    """
    if executor == "ray":
        return _run_ray(runs, out_dir, address, workers, progress)
    if executor == "local":
        return _run_local(runs, out_dir, workers, progress)
    raise ExperimentError(f"executor = {executor!r}: expected one of {EXECUTORS}")
