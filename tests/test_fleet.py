"""The fleet's worker protocol: typed messages, and worker exceptions that keep their type."""

import dataclasses
import pickle
import subprocess
import sys
import threading
from multiprocessing import Pipe
from pathlib import Path

import numpy as np
import pytest

from flight.aircraft_state import AircraftLost, LostStatus
from flight.autopilot_gains import measure_authority
from flight.envelope import envelope_for, measure_trim_range
from flight.fleet import Fleet
from flight.models import TrimError
from flight.reference import TimedWaypoints
from flight.schedule import FLOWN_TRAJECTORY
from flight.vehicle import StepOrder, StepResult, VehicleSetup
from flight.worker_protocol import (
    Failed,
    Message,
    MessageKind,
    Ready,
    Stats,
    Step,
    Stepped,
    Stop,
    WorkerTraceback,
    _expect,
    _serve,
)

ORIGIN = (47.0, 8.0, 400.0)


def _setup(vehicle_id: int, airspeed_mps: float) -> VehicleSetup:
    """Set up a c172x at 300 m heading north (it trims from about 20 m/s)."""
    return VehicleSetup(
        vehicle_id=vehicle_id, model="c172x", aircraft_dir=None, envelope=envelope_for("c172x"),
        origin=ORIGIN, start=(0.0, 0.0, 300.0), heading_rad=0.0, airspeed_mps=airspeed_mps,
        trim_range=measure_trim_range("c172x"), authority=measure_authority("c172x"),
        trajectory=FLOWN_TRAJECTORY,
    )  # fmt: skip


def _messages() -> list[Message]:
    """One message of each kind, with payloads."""
    order = StepOrder(3, TimedWaypoints(np.array([[0.0, 300.0]]), np.array([6.0]),
                                        np.array([40.0])), 6.0, 300.0, ("engine",))  # fmt: skip
    a = np.arange(3.0)
    result = StepResult(3, {"t": a}, {"t": a}, False, "", 0.01, 0.02, {"samples": 3.0}, None)
    return [Step([order]), Stop(), Ready(), Stepped([result]), Stats({3: {"solves": 2.0}}),
            Failed.of(TrimError("JSBSim could not trim"), "start")]  # fmt: skip


def test_each_message_kind_has_one_class_and_round_trips() -> None:
    msgs = _messages()
    assert sorted(m.kind.name for m in msgs) == sorted(k.name for k in MessageKind)
    for msg in msgs:
        back = pickle.loads(pickle.dumps(msg))
        assert type(back) is type(msg) and back.kind is msg.kind
        for f in dataclasses.fields(msg):
            a, b = getattr(msg, f.name), getattr(back, f.name)
            if isinstance(a, BaseException):
                assert type(b) is type(a) and b.args == a.args
            else:
                assert repr(b) == repr(a), f.name  # numpy payloads compare by their repr


def test_a_failure_that_does_not_pickle_arrives_as_a_runtime_error_naming_its_type() -> None:
    class Local(ValueError):  # a local class cannot be pickled by reference
        pass

    sent = Failed.of(Local("bad value"), "step")
    assert type(sent.error) is RuntimeError and str(sent.error) == "Local: bad value"
    assert "Local: bad value" in sent.traceback


def test_an_aircraft_loss_keeps_its_type_and_status_across_the_pipe() -> None:
    err = AircraftLost(LostStatus("ground", 3.0, "10.0 m above ground"))
    sent = pickle.loads(pickle.dumps(Failed.of(err, "step")))
    assert type(sent.error) is AircraftLost and sent.error.status == err.status


def test_a_trim_error_in_a_worker_start_is_re_raised_as_a_trim_error() -> None:
    """The worker's loop on one end of a real pipe; its start fails to trim."""
    parent, child = Pipe()
    worker = threading.Thread(target=_serve, args=(child, [_setup(0, 5.0)]))
    worker.start()
    with pytest.raises(TrimError, match="could not trim") as info:
        _expect(parent.recv(), Ready)
    worker.join(timeout=30)
    assert not worker.is_alive()  # a failed start ends the worker
    assert isinstance(info.value.__cause__, WorkerTraceback)
    assert "TrimError" in str(info.value.__cause__)  # the worker's own traceback
    assert info.value.__notes__ == ["raised in a flight worker during its start"]


def test_an_unexpected_answer_is_named_by_its_kind() -> None:
    with pytest.raises(RuntimeError, match="answered STATS where STEPPED was due"):
        _expect(Stats({}), Stepped)


def test_a_worker_process_that_cannot_trim_stops_the_fleet_with_a_trim_error() -> None:
    """Vehicle 0 flies in the worker process (the parent keeps the last share) and fails."""
    with pytest.raises(TrimError, match="could not trim 'c172x'") as info:
        Fleet([_setup(0, 5.0), _setup(1, 50.0)], workers=2)
    assert info.value.__notes__ == ["raised in a flight worker during its start"]


SCRIPT = '''\
import sys

print("script body run", flush=True)

if __name__ == "__main__":
    sys.path.insert(0, {tests!r})
    from test_fleet import _setup

    from flight.fleet import Fleet

    fleet = Fleet([_setup(0, 50.0), _setup(1, 50.0)], workers=2)
    fleet.close()
    print("fleet of shares", fleet.shares, flush=True)
'''


def test_a_worker_process_starts_without_re_running_the_parents_main_script(
    tmp_path: Path,
) -> None:
    """A spawned worker would run the script's body again (as ``__mp_main__``): once only."""
    script = tmp_path / "parent.py"
    script.write_text(SCRIPT.format(tests=str(Path(__file__).parent)), encoding="utf-8")
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=120, check=True)  # fmt: skip
    assert done.stdout.splitlines() == ["script body run", "fleet of shares (1, 1)"]
