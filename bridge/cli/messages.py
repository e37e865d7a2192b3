"""Lines ``uavsearch`` prints about a finished run, shared by the grid and flown commands."""

from __future__ import annotations

import signal
from pathlib import Path
from typing import Any

from bridge.outputs.signals import stop_signal


def stopped_line(out: Path) -> str:
    """Say a run was stopped (Ctrl-C, or the signal named) and where its finished steps are."""
    signum = stop_signal()
    how = ("interrupted" if signum in (None, signal.SIGINT)
           else f"stopped by {signal.Signals(signum).name}")
    return f"{how}: the finished steps are in {out}"


def protocol_line(summary: dict[str, Any]) -> str | None:
    """Say what a ``[learning]`` run did (Sec. 8 protocol), or None for a run without one."""
    p = summary.get("protocol")
    if p is None:
        return None
    trained = (f"trained {p['n_train']} steps on the grid (learning.n_train, cells reset after "
               f"{p['reset_after_visits']} visits)" if p["n_train"] else "nothing to train")
    return (f"[learning]: {trained}, then searched {p['n_eval']} steps (learning.n_eval) with "
            f"learning off; train.csv")
