"""The Ray session runs execute on, started one way for every caller.

Experiments run whole runs as Ray tasks (:mod:`bridge.studies.experiment`); a flown run flies
its fleet's worker shares on Ray actors (:class:`flight.crews.RayCrew`). Both open
:func:`ray_session`: the session already running if there is one (left running), else a local
cluster of ``workers`` CPUs, or the cluster at ``address``, shut down at the end. Ray is the
optional ``ray`` extra, imported only here and only when asked for.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import ModuleType

from bridge.config.errors import InputError
from bridge.process import STOP_SIGNALS

RAY_EXTRA = "--executor ray needs the optional ray extra: pip install 'uavsearch[ray]'"
"""What a user without Ray installed is told."""


@contextlib.contextmanager
def ray_session(
    workers: int, address: str | None = None, *, missing: type[InputError] = InputError
) -> Iterator[ModuleType]:
    """Yield the ``ray`` module with a session running: the current one, or one started here.

    ``workers``: CPUs of a local cluster started here (one per task or actor); ``address``:
    join that cluster instead. A session started here is shut down when the block ends, one
    found running is left as it was. ``missing``: the error raised when Ray is not installed.
    """
    try:
        import ray
    except ImportError:
        raise missing(RAY_EXTRA) from None
    started = not ray.is_initialized()
    if started:
        with _stop_handlers_kept():
            if address is None:
                ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
            else:
                ray.init(address=address, log_to_driver=False)
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()


@contextlib.contextmanager
def _stop_handlers_kept() -> Iterator[None]:
    """Put back the SIGINT and SIGTERM handlers the block replaced (main thread only).

    Starting a local cluster installs Ray's own SIGTERM handler in this process (it kills the
    cluster and exits 1), which would replace a run's
    :class:`~bridge.process.StopHandler` and lose the finished steps' outputs.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    kept = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, handler in kept.items():
            signal.signal(s, handler)
