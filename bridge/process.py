"""Stopping on SIGINT or SIGTERM without losing a run's outputs.

The command line installs a :class:`StopHandler` for both signals: the first raises
``KeyboardInterrupt`` where the run is (so SIGTERM, what ``timeout`` and batch schedulers send,
stops a run exactly as Ctrl-C does), and every later one only says the run is stopping, so a
second Ctrl-C cannot cut short the writing of the finished steps' outputs. Writers of
end-of-run files hold both signals in :func:`deferred_signals` and deliver them afterwards.

A KeyboardInterrupt raised inside a native call can be swallowed there: CasADi catches it in a
trajectory solve, which then just fails (and falls back). Runners therefore call
:func:`raise_if_stopping` after every step, so a stop that was asked for always happens.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator
from types import FrameType
from typing import Any

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
"""The signals that stop a run, keeping its outputs."""

STOPPING_NOTE = b"stopping: writing the outputs of the finished steps (SIGKILL stops at once)\n"
"""What a signal after the first prints on stderr."""


class StopHandler:
    """SIGINT/SIGTERM handler: the first signal raises KeyboardInterrupt, later ones are noted."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._old: dict[int, Any] = {}

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        """Start stopping on the first signal (KeyboardInterrupt); only say so on later ones."""
        if self.signum is None:
            self.signum = signum
            raise KeyboardInterrupt
        os.write(2, STOPPING_NOTE)

    def __enter__(self) -> StopHandler:
        if threading.current_thread() is threading.main_thread():
            self._old = {s: signal.signal(s, self) for s in STOP_SIGNALS}
            _installed.append(self)
        return self

    def __exit__(self, *exc: object) -> None:
        for s, old in self._old.items():
            signal.signal(s, signal.SIG_DFL if old is None else old)
        if self._old:
            _installed.remove(self)
        self._old = {}


_installed: list[StopHandler] = []
"""The installed handlers, innermost last (signal dispositions change while outputs are held)."""


def stop_signal() -> int | None:
    """Return the signal that started stopping under the installed :class:`StopHandler`, if any."""
    return _installed[-1].signum if _installed else None


def raise_if_stopping() -> None:
    """Raise KeyboardInterrupt if a stop signal came (its own KeyboardInterrupt was swallowed)."""
    if stop_signal() is not None:
        raise KeyboardInterrupt


def stopped_by_signal(err: BaseException) -> bool:
    """Whether ``err`` ended a run because a stop signal came.

    Its KeyboardInterrupt, or any error once a signal came: a native call may have turned the
    interrupt into another (a binding that wraps it, a solve it made fail).
    """
    return isinstance(err, KeyboardInterrupt) or stop_signal() is not None


@contextlib.contextmanager
def deferred_signals() -> Iterator[None]:
    """Hold SIGINT and SIGTERM while the block writes outputs, then deliver those that came."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[signal.Signals] = []

    def hold(signum: int, frame: FrameType | None) -> None:
        caught.append(signal.Signals(signum))

    old = {s: signal.signal(s, hold) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, signal.SIG_DFL if handler is None else handler)
        for s in dict.fromkeys(caught):
            signal.raise_signal(s)
