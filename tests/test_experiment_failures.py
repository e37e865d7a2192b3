"""A run that fails does not stop its experiment: it is recorded, tabulated, reported, retried.

The failures are real, not mocked: a strategy plug-in misconfigured so that it raises at its
first decision (``bridge.env:PolicyStrategy`` with ``os.path:join`` as the policy: a Python
function that binds ``(obs, agent, rng)``, so the scenario builds, and raises ``TypeError`` when
asked for a move, which the plug-in wrapper reports as a ``PluginError`` mid-run), a policy module
that is not importable where the run runs (then is), and a policy that kills its worker process
(``os._exit``).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from scaffold import grid_toml

from bridge.cli.main import main
from bridge.studies.experiment import run_experiment
from bridge.studies.report import write_report
from bridge.studies.status import ERROR_FILE

BASE = grid_toml("tiny", 10)

BROKEN = ('{ strategy = { kind = "plugin", plugin = "bridge.env:PolicyStrategy", '
          'settings = { policy = "%s" } } }')
"""A variant's ``set`` flying a per-agent policy through the env-policy adapter."""

FAILS_AT_FIRST_DECISION = BROKEN % "os.path:join"

ALL_LOST = '{ losses = [{ vehicle = 0, step = 3 }, { vehicle = 1, step = 3 }, ' \
           '{ vehicle = 2, step = 4 }] }'

FLAKY_MODULE = "uavsearch_test_flaky_policy"
"""A policy module the tests make importable only after a first invocation failed on it."""


def experiment(folder: Path, variants: dict[str, str], *, seeds: int = 2,
               workers: int = 2) -> Path:
    """Write the tiny base scenario and an experiment of ``variants`` (name -> set) in it."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.toml").write_text(BASE, encoding="utf-8")
    text = (f'name = "fails"\nreport = "paper"\nbases = ["base.toml"]\nseeds = {seeds}\n'
            f'workers = {workers}\n')
    for name, overrides in variants.items():
        text += f'[[variants]]\nname = "{name}"\n' + (f"set = {overrides}\n" if overrides else "")
    path = folder / "exp.toml"
    path.write_text(text, encoding="utf-8")
    return path


def rows(path: Path) -> list[dict[str, str]]:
    """Read a CSV file as dicts."""
    with path.open(encoding="utf-8") as f:
        return list(csv.DictReader(f))


def summary(out: Path, run_id: str) -> dict:
    """Read a run folder's summary."""
    return json.loads((out / "runs" / run_id / "summary.json").read_text(encoding="utf-8"))


def stamps(out: Path) -> dict[str, int]:
    """Map each run id to the modification time (ns) of its folder's summary."""
    return {p.parent.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*/summary.json")}


def policy_module(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, name: str, source: str) -> None:
    """Write module ``name`` with ``source`` under ``tmp_path`` and make it importable.

    Forked pool workers inherit the path.
    """
    modules = tmp_path / "modules"
    modules.mkdir(exist_ok=True)
    (modules / f"{name}.py").write_text(source, encoding="utf-8")
    monkeypatch.syspath_prepend(str(modules))


@pytest.mark.parametrize("workers", [2, 1])
def test_a_failed_run_is_recorded_and_the_others_go_on(tmp_path: Path, workers: int) -> None:
    path = experiment(tmp_path / "exp", {"greedy": "", "broken": FAILS_AT_FIRST_DECISION,
                                         "again": '{ "team.count" = 2 }'}, workers=workers)
    out = run_experiment(path, out=tmp_path / "out")
    for run_id in ("tiny-greedy-s0", "tiny-greedy-s1", "tiny-again-s0", "tiny-again-s1"):
        done = summary(out, run_id)
        assert "status" not in done and done["final_certainty"] > 0  # complete, as always
        assert (out / "runs" / run_id / "eval.csv").is_file()
    for seed in (0, 1):
        folder = out / "runs" / f"tiny-broken-s{seed}"
        failed = summary(out, folder.name)
        assert failed["status"] == "failed" and failed["error_type"] == "PluginError"
        assert failed["error"].startswith(
            "PluginError: strategy plugin bridge.env:PolicyStrategy failed in decide: TypeError")
        assert "\n" not in failed["error"] and failed["traceback"] == ERROR_FILE
        assert failed["seed"] == seed and failed["variant"] == "broken"
        trace = (folder / ERROR_FILE).read_text(encoding="utf-8")
        assert trace.startswith("Traceback") and "bridge/env.py" in trace
        assert trace.rstrip().endswith(failed["error"].removeprefix("PluginError: "))
    table = {r["run_id"]: r for r in rows(out / "runs.csv")}
    assert len(table) == 6
    assert {k: r["status"] for k, r in table.items() if r["variant"] == "broken"} == {
        "tiny-broken-s0": "failed", "tiny-broken-s1": "failed"}
    assert {r["status"] for r in table.values() if r["variant"] != "broken"} == {"complete"}
    assert table["tiny-broken-s0"]["reason"] == summary(out, "tiny-broken-s0")["error"]
    assert table["tiny-broken-s0"]["final_certainty"] == ""  # no figures for a failed run
    curves = {r["run_id"] for r in rows(out / "certainty.csv")}
    assert curves == {k for k in table if "broken" not in k}


def test_the_cli_exits_1_after_writing_everything_and_a_rerun_retries_only_failures(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = experiment(tmp_path / "exp", {"greedy": "", "broken": FAILS_AT_FIRST_DECISION})
    out = tmp_path / "out"
    args = ["experiment", str(path), "--out", str(out), "--quiet"]
    assert main(args) == 1
    printed = capsys.readouterr()
    assert printed.out == f"{out}\n"
    assert printed.err.count("\n") == 1 and printed.err.startswith("error: 2 run(s) failed")
    assert str(out / "runs.csv") in printed.err and str(out / "report.md") in printed.err
    assert f"<run_id>/{ERROR_FILE}" in printed.err
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "Runs by status: 2 complete, 2 failed." in report
    assert "## Failed runs (left out of the statistics)" in report
    assert "- `tiny-broken-s1`: PluginError: strategy plugin" in report
    assert f"(traceback: runs/tiny-broken-s1/{ERROR_FILE})" in report
    assert {r["variant"] for r in rows(out / "steps_to.csv")} == {"greedy"}
    before = stamps(out)
    assert main(args) == 1  # retried, failed again: the same settings, the same error
    printed = capsys.readouterr()
    assert "2 run(s) failed before (first: tiny-broken-s0: PluginError" in printed.err
    after = stamps(out)
    assert {k for k in before if after[k] != before[k]} == {"tiny-broken-s0", "tiny-broken-s1"}


def test_a_transient_failure_is_retried_and_then_complete(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    policy = f"{FLAKY_MODULE}:first_allowed"
    path = experiment(tmp_path / "exp", {"greedy": "", "flaky": BROKEN % policy}, workers=1)
    out = run_experiment(path, out=tmp_path / "out")
    failed = summary(out, "tiny-flaky-s0")
    assert failed["status"] == "failed" and failed["error_type"] == "InputError"
    assert f"ModuleNotFoundError: No module named '{FLAKY_MODULE}'" in failed["error"]
    assert [r["status"] for r in rows(out / "runs.csv")] == ["complete"] * 2 + ["failed"] * 2
    policy_module(tmp_path, monkeypatch, FLAKY_MODULE,  # the module is importable now
                  "import numpy as np\n\n\ndef first_allowed(obs, agent, rng):\n"
                  '    return int(np.flatnonzero(obs["action_mask"])[0])\n')
    before = stamps(out)
    run_experiment(path, out=out)
    after = stamps(out)
    assert {k for k in before if after[k] != before[k]} == {"tiny-flaky-s0", "tiny-flaky-s1"}
    redone = summary(out, "tiny-flaky-s0")
    assert "status" not in redone and redone["mode"] == "plugin-PolicyStrategy"
    assert not (out / "runs" / "tiny-flaky-s0" / ERROR_FILE).exists()
    table = rows(out / "runs.csv")
    assert len(table) == 4 and "status" not in table[0]  # all complete: the table as always


def test_a_worker_that_dies_fails_only_its_run(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    policy_module(tmp_path, monkeypatch, "uavsearch_test_dying_policy",
                  "import os\n\n\ndef die(obs, agent, rng):\n    os._exit(3)\n")
    path = experiment(tmp_path / "exp", {
        "greedy": "", "dies": BROKEN % "uavsearch_test_dying_policy:die",
        "again": '{ "team.count" = 2 }'}, workers=2)
    out = run_experiment(path, out=tmp_path / "out")
    table = {r["run_id"]: r for r in rows(out / "runs.csv")}
    assert {k: r["status"] for k, r in table.items()} == {
        "tiny-greedy-s0": "complete", "tiny-greedy-s1": "complete",
        "tiny-dies-s0": "failed", "tiny-dies-s1": "failed",
        "tiny-again-s0": "complete", "tiny-again-s1": "complete"}
    for seed in (0, 1):
        assert summary(out, f"tiny-dies-s{seed}")["error_type"] == "BrokenProcessPool"
        assert "BrokenProcessPool" in (out / "runs" / f"tiny-dies-s{seed}" / ERROR_FILE
                                       ).read_text(encoding="utf-8")


def test_a_point_whose_runs_all_failed_leaves_reports_that_say_so(tmp_path: Path) -> None:
    path = experiment(tmp_path / "exp", {"broken": FAILS_AT_FIRST_DECISION}, workers=1)
    out = run_experiment(path, out=tmp_path / "out")
    assert [r["status"] for r in rows(out / "runs.csv")] == ["failed", "failed"]
    assert rows(out / "certainty.csv") == []
    report = write_report(out).read_text(encoding="utf-8")
    assert "0 runs:" in report and "Runs by status: 2 failed." in report
    assert "`tiny-broken-s0`" in report and "`tiny-broken-s1`" in report


def test_run_statuses_are_in_the_table_and_counted(tmp_path: Path) -> None:
    path = experiment(tmp_path / "exp", {"greedy": "", "lost": ALL_LOST}, workers=1)
    out = run_experiment(path, out=tmp_path / "out")
    assert summary(out, "tiny-lost-s0")["status"] == "all-lost"
    assert "status" not in summary(out, "tiny-greedy-s0")
    assert [r["status"] for r in rows(out / "runs.csv")] == ["complete"] * 2 + ["all-lost"] * 2
    report = write_report(out).read_text(encoding="utf-8")
    assert "Runs by status: 2 all-lost, 2 complete." in report
    assert "## Failed runs" not in report


def test_ctrl_c_in_a_run_still_stops_the_experiment(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    policy_module(tmp_path, monkeypatch, "uavsearch_test_ctrl_c_policy",
                  "def press(obs, agent, rng):\n    raise KeyboardInterrupt\n")
    path = experiment(tmp_path / "exp", {
        "greedy": "", "stop": BROKEN % "uavsearch_test_ctrl_c_policy:press"}, workers=1)
    with pytest.raises(KeyboardInterrupt):
        run_experiment(path, out=tmp_path / "out")
    out = tmp_path / "out"
    assert sorted(p.name for p in (out / "runs").iterdir()) == ["tiny-greedy-s0",
                                                                "tiny-greedy-s1"]
    assert [r["run_id"] for r in rows(out / "runs.csv")] == ["tiny-greedy-s0", "tiny-greedy-s1"]


FLOWN = """name = "flown-fails"
report = "flyability"
bases = ["%s"]
seeds = 1
workers = 1
flown = true
[[variants]]
name = "ok"
set = { "steps" = 2, "team.count" = 2, "area.lx" = 4, "area.ly" = 3 }
[[variants]]
name = "broken"
set = { "steps" = 2, "team.count" = 2, "area.lx" = 4, "area.ly" = 3, strategy = %s }
[[variants]]
name = "small"
set = { "steps" = 2, "team.count" = 2, "area.lx" = 4, "area.ly" = 3, "flight.cell_size_m" = 150.0 }
"""


def test_a_flown_run_failing_in_flight_is_listed_in_the_flyability_report(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    base = Path(__file__).resolve().parents[1] / "scenarios" / "flyability-base.toml"
    strategy = ('{ kind = "plugin", plugin = "bridge.env:PolicyStrategy", '
                'settings = { policy = "os.path:join" } }')
    path = tmp_path / "flown.toml"
    path.write_text(FLOWN % (base, strategy), encoding="utf-8")
    out = tmp_path / "out"
    assert main(["experiment", str(path), "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "error: 1 run(s) failed" in err and str(out / "flyability.md") in err
    failed = summary(out, "flyability-base-broken-s0")
    assert failed["status"] == "failed" and failed["error_type"] == "PluginError"
    assert failed["flight"]["partial"] is True  # what the flight wrote before it failed
    assert failed["flyability"]["status"] == "failed"
    assert failed["flyability"]["reason"] == failed["error"]
    assert (out / "runs" / "flyability-base-broken-s0" / "metrics.csv").is_file()
    table = {r["variant"]: r for r in rows(out / "runs.csv")}
    assert {v: r["status"] for v, r in table.items()} == {
        "ok": "complete", "broken": "failed", "small": "refused"}
    assert table["small"]["reason"].startswith("flyability-base: flight.cell_size_m = 150.0")
    points = {p["variant"]: p for p in rows(out / "flyability.csv")}
    assert points["broken"]["failed"] == "1" and points["broken"]["flyable"] == "False"
    assert points["broken"]["visits_flown_min"] == ""  # no figures from a failed run
    assert points["broken"]["failure_reasons"] == f"seed 0: {failed['error']}"
    assert points["ok"]["failed"] == "0" and points["ok"]["flyable"] == "True"
    report = (out / "flyability.md").read_text(encoding="utf-8")
    assert "Runs by status: 1 complete, 1 failed, 1 refused." in report
    assert "## Failed (left out of the figures)" in report
    assert "- c172x 300 m, wind 0 m/s, seed 0 (`flyability-base-broken-s0`): PluginError" in report


def test_the_benchmark_goes_on_past_a_failed_run(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    suite = tmp_path / "suite"
    suite.mkdir()
    (suite / "tiny.toml").write_text(BASE, encoding="utf-8")
    out = tmp_path / "bench"
    # the adapter without its policy setting: the factory refuses it where the run is built
    args = ["benchmark", "--suite", str(suite), "--seeds", "2", "--out", str(out), "--workers",
            "2", "--quiet", "--no-plot", "--strategies", "greedy",
            "plugin:bridge.env:PolicyStrategy"]
    assert main(args) == 1
    printed = capsys.readouterr()
    assert printed.err.startswith("error: 2 run(s) failed") and printed.err.count("\n") == 1
    assert [r["strategy"] for r in rows(out / "benchmark.csv")] == ["greedy"]
    text = (out / "benchmark.md").read_text(encoding="utf-8")
    assert "## Failed runs (2, left out of the table; a rerun retries them)" in text
    assert "- `tiny--plugin_bridge.env_PolicyStrategy--s0` (tiny, plugin:bridge.env:" in text
    assert "missing 1 required positional argument: 'policy'" in text
    before = stamps(out)
    assert main(args) == 1
    after = stamps(out)
    assert {k for k in before if after[k] != before[k]} == {
        "tiny--plugin_bridge.env_PolicyStrategy--s0", "tiny--plugin_bridge.env_PolicyStrategy--s1"}
