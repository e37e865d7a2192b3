"""JSBSim plumbing shared by the aircraft wrapper and the envelope measurement.

Loads a model (listed by :mod:`flight.catalog`: bundled with ``jsbsim`` or in a user folder)
into a quiet ``FGFDMExec``, and trims it in wings-level, constant-altitude flight. JSBSim writes
some messages (trim diagnostics, model warnings) straight to the C++ streams whatever its debug
level, so loading and trimming run with the process's stdout/stderr file descriptors pointed
at ``/dev/null``.
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import math
import os
import sys
from collections.abc import Iterator
from pathlib import Path

import jsbsim

from flight.catalog import available_models, has_model

FT = 0.3048
"""Metres per foot."""

jsbsim.FGJSBBase().debug_lvl = 0

_LIBC = ctypes.CDLL(None) if sys.platform != "win32" else None
"""The C library of this process, to flush its stdio buffers (see :func:`silenced`)."""


class UnknownModelError(ValueError):
    """The requested aircraft model is not among the available ones."""


class TrimError(RuntimeError):
    """JSBSim could not trim the aircraft in level flight at the requested condition."""


@contextlib.contextmanager
def silenced() -> Iterator[None]:
    """Discard JSBSim's console output for the block.

    The ``jsbsim`` module writes some C++ stream output through Python's ``sys.stdout`` and
    ``sys.stderr`` (seen where they are not file descriptors 1 and 2: notebooks, pytest's
    capture) and some straight to the descriptors, so both are redirected: the Python streams
    to a discarding stream and descriptors 1 and 2 to /dev/null. C's stdio buffers are flushed
    before the descriptors are restored, else buffered text would surface on the real ones.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    _flush_c_streams()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    sink = io.StringIO()
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
            yield
    finally:
        _flush_c_streams()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


def _flush_c_streams() -> None:
    """Flush every C stdio output stream (``fflush(NULL)``); a no-op where libc is not found."""
    if _LIBC is not None:
        _LIBC.fflush(None)


def make_fdm(
    model: str, aircraft_dir: str | os.PathLike[str] | None = None, rate_hz: float = 120.0
) -> jsbsim.FGFDMExec:
    """Load ``model`` into a new quiet ``FGFDMExec`` integrating at ``rate_hz``.

    Raises UnknownModelError (listing the available models) for an unknown name.
    """
    where = str(aircraft_dir) if aircraft_dir is not None else "the jsbsim package"
    if not has_model(model, aircraft_dir):
        raise UnknownModelError(f"unknown aircraft model {model!r} in {where}; available: "
                                f"{', '.join(available_models(aircraft_dir))}")  # fmt: skip
    if not rate_hz > 0:
        raise ValueError(f"rate_hz must be positive, got {rate_hz}")
    with silenced():
        fdm = jsbsim.FGFDMExec(None)
        fdm.set_debug_level(0)
        if aircraft_dir is not None:
            fdm.set_aircraft_path(str(Path(aircraft_dir).resolve()))
        ok = fdm.load_model(model)
        if ok:  # models that declare <output> files: point them at /dev/null, switch them off
            for i in range(64):  # (JSBSim may report on stderr that it cannot open the name)
                if not fdm.set_output_filename(i, os.devnull):
                    break
            fdm.disable_output()
    if not ok:
        raise UnknownModelError(f"JSBSim failed to load model {model!r} from {where}")
    fdm.set_dt(1.0 / rate_hz)
    return fdm


def engine_count(fdm: jsbsim.FGFDMExec) -> int:
    """Count the engines of the loaded model."""
    return int(fdm.get_propulsion().get_num_engines())


def trim_level(
    fdm: jsbsim.FGFDMExec,
    lat_deg: float,
    lon_deg: float,
    alt_m: float,
    ground_m: float,
    heading_rad: float,
    airspeed_mps: float,
) -> None:
    """Set the initial condition and trim wings-level, level flight (JSBSim full trim).

    ``alt_m`` and ``ground_m`` are ellipsoid heights (m) of the aircraft and of the flat
    terrain below it; ``airspeed_mps`` is true airspeed. Engines are started with full-rich
    mixture, gear up, flaps up. Raises TrimError when JSBSim cannot trim.
    """
    if alt_m - ground_m <= 0.0:
        raise ValueError(f"altitude {alt_m} m must be above the ground {ground_m} m")
    fdm["ic/lat-geod-deg"] = lat_deg
    fdm["ic/long-gc-deg"] = lon_deg
    fdm["ic/terrain-elevation-ft"] = ground_m / FT
    fdm["ic/h-agl-ft"] = (alt_m - ground_m) / FT
    fdm["ic/psi-true-rad"] = heading_rad % (2.0 * math.pi)
    fdm["ic/vt-fps"] = airspeed_mps / FT
    fdm["ic/gamma-rad"] = 0.0
    fdm["ic/phi-rad"] = 0.0
    fdm["ic/beta-rad"] = 0.0
    fdm["ic/p-rad_sec"] = 0.0
    fdm["ic/q-rad_sec"] = 0.0
    fdm["ic/r-rad_sec"] = 0.0
    with silenced():
        fdm.run_ic()
        fdm["propulsion/set-running"] = -1
        for i in range(engine_count(fdm)):
            fdm[f"fcs/mixture-cmd-norm[{i}]"] = 1.0
            fdm[f"fcs/throttle-cmd-norm[{i}]"] = 0.7
        fdm["fcs/aileron-cmd-norm"] = 0.0
        fdm["fcs/rudder-cmd-norm"] = 0.0
        fdm["fcs/flap-cmd-norm"] = 0.0
        fdm["gear/gear-cmd-norm"] = 0.0
        try:
            fdm["simulation/do_simple_trim"] = 1
        except jsbsim.TrimFailureError as exc:
            raise TrimError(
                f"JSBSim could not trim {fdm.get_model_name()!r} level at "
                f"{airspeed_mps:.1f} m/s true airspeed, {alt_m - ground_m:.0f} m above ground"
            ) from exc
