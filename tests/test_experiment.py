"""Experiments: a small one runs locally, a rerun skips what finished, Ray matches local."""

import csv
import json
import os
import shutil
from pathlib import Path

import pytest
from scaffold import grid_toml

from bridge.studies.experiment import run_experiment
from bridge.studies.experiment_spec import ExperimentError, expand, load_experiment
from bridge.studies.report import write_report

SMOKE = Path(__file__).resolve().parents[1] / "scenarios" / "experiments" / "smoke.toml"


def _summaries(out: Path) -> dict[str, dict]:
    result = {}
    for p in sorted((out / "runs").iterdir()):
        s = json.loads((p / "summary.json").read_text())
        s.pop("wall_s")
        result[p.name] = s
    return result


@pytest.fixture(scope="module")
def local_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("smoke")
    run_experiment(SMOKE, out=out)
    return out


def test_small_experiment_runs_locally(local_run: Path) -> None:
    runs = expand(load_experiment(SMOKE), SMOKE.parent)
    assert len(runs) == 10  # 5 variants x 2 seeds; greedy's superseded grid key dropped
    with (local_run / "runs.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert sorted(r["run_id"] for r in rows) == sorted(r.run_id for r in runs)
    modes = {r["variant"]: (r["mode"], r["tie_break"]) for r in rows}
    assert modes == {
        "greedy": ("greedy", "random"),
        "cl": ("cl", "random"),
        "ocl-0.5": ("ocl", "random"),
        "greedy-first": ("greedy", "first"),
        "cl-first": ("cl", "first"),
    }
    for r in rows:
        assert int(r["n_eval"]) == 40
        assert int(r["n_train"]) == (0 if r["mode"] == "greedy" else 5)
        assert 0.0 < float(r["final_certainty"]) <= 1.0
    with (local_run / "certainty.csv").open() as f:
        assert sum(1 for _ in f) == 1 + 10 * 41  # header + steps 0..40 of every run


def test_rerun_skips_finished_and_reproduces(local_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "copy"
    shutil.copytree(local_run, out)
    before = _summaries(out)
    removed = sorted(before)[0]
    shutil.rmtree(out / "runs" / removed)
    kept = {p.name: (p / "summary.json").stat().st_mtime_ns for p in (out / "runs").iterdir()}
    run_experiment(SMOKE, out=out, workers=1)
    after = _summaries(out)
    assert after == before  # the rerun run is identical, seed for seed
    for name, mtime in kept.items():
        assert (out / "runs" / name / "summary.json").stat().st_mtime_ns == mtime


def test_interrupted_experiment_keeps_what_finished(tmp_path: Path, local_run: Path) -> None:
    out = tmp_path / "partial"
    run_experiment(SMOKE, out=out, workers=1, limit=2)
    assert len(list((out / "runs").iterdir())) == 2
    with (out / "runs.csv").open() as f:
        assert len(list(csv.DictReader(f))) == 2
    run_experiment(SMOKE, out=out, workers=2)
    assert _summaries(out) == _summaries(local_run)  # one process == two processes


def test_report_from_smoke(local_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "rep"
    shutil.copytree(local_run, out)
    path = write_report(out)
    text = path.read_text()
    assert "## Verdicts" in text and "Greedy performs much worse" in text
    claim2 = text[text.index("2. *Greedy") : text.index("3. *OCL")]
    assert "random: **" in claim2 and "first: **" in claim2  # a verdict per tie-break rule
    assert "   - tie-break first: greedy" in claim2
    with (out / "prediction_mae.csv").open() as f:
        rules = {(r["tie_break"], r["variant"]) for r in csv.DictReader(f)}
    assert rules == {
        ("random", "greedy"),
        ("random", "CL"),
        ("random", "OCL π=0.5"),
        ("first", "greedy"),
        ("first", "CL"),
    }
    assert (out / "fig5_certainty.png").is_file() and (out / "steps_to.csv").is_file()


def test_bad_experiment_file_names_the_field(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nbases = ["a.toml"]\nseeds = "many"\n')
    with pytest.raises(ExperimentError, match="seeds"):
        load_experiment(bad)
    # a scenario given where an experiment file is expected: the missing key, not a dump
    bad.write_text('steps = 5\n[area]\nlx = 4\nly = 4\n')
    with pytest.raises(ExperimentError, match=r"bad\.toml: name: required key missing$"):
        load_experiment(bad)
    bad.write_bytes(b"\xff\xfe")
    with pytest.raises(ExperimentError, match="not a text file"):
        load_experiment(bad)


def test_report_key_is_required_and_checked_in_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    head = 'name = "x"\nbases = ["a.toml"]\n'
    accepted = '"paper", "communication", "flyability"'
    bad.write_text(head)
    with pytest.raises(ExperimentError) as info:
        load_experiment(bad)
    assert str(info.value) == f"{bad}: report: required key missing; expected one of {accepted}"
    bad.write_text(head + 'report = "papers"\n')
    with pytest.raises(ExperimentError) as info:
        load_experiment(bad)
    assert str(info.value) == f"{bad}: report = 'papers': expected one of {accepted}"
    bad.write_text(head + 'report = "flyability"\n')
    with pytest.raises(ExperimentError, match=r"report = 'flyability': a grid-only experiment"):
        load_experiment(bad)
    bad.write_text(head + 'report = "paper"\nflown = true\n')
    with pytest.raises(ExperimentError, match=r"report = 'paper': a flown experiment .*flyabil"):
        load_experiment(bad)
    bad.write_text(head + 'report = "communication"\n[grid]\n"communication.loss" = [0.0]\n')
    with pytest.raises(ExperimentError, match=r"expects every run to vary communication\.range"):
        load_experiment(bad)
    for line in ('report = "paper"', 'report = "communication"\n[grid]\n'
                 '"communication.loss" = [0.0]\n"communication.range_cells" = [1]'):
        bad.write_text(f"{head}{line}\n")
        assert load_experiment(bad).report == line.split('"')[1]


def test_every_shipped_experiment_names_its_report() -> None:
    for path in sorted(SMOKE.parent.glob("*.toml")):
        spec = load_experiment(path)
        assert spec.report == ("flyability" if spec.flown else
                               "communication" if "communication" in path.name else "paper")


def test_ray_executor_matches_local(local_run: Path, tmp_path: Path) -> None:
    pytest.importorskip("ray")
    out = tmp_path / "ray"
    # One learning run on one Ray worker: the path is the same for ten (Ray starts in seconds).
    run_experiment(SMOKE, out=out, executor="ray", workers=1, limit=1)
    ray_runs = _summaries(out)
    assert len(ray_runs) == 1
    assert ray_runs == {k: v for k, v in _summaries(local_run).items() if k in ray_runs}


TINY_BASE = grid_toml("tiny", 10, seed=0, count=2, C=0.1)

TINY_EXPERIMENT = """\
name = "tiny"
report = "paper"
bases = ["tiny.toml"]
seeds = 2
workers = 1
[[variants]]
name = "greedy"
set = {{ "steps" = {greedy} }}
[[variants]]
name = "random"
set = {{ "steps" = 10, "strategy" = {{ kind = "random" }} }}
"""


def _n_eval(out: Path) -> dict[str, int]:
    with (out / "runs.csv").open() as f:
        return {r["run_id"]: int(r["n_eval"]) for r in csv.DictReader(f)}


def test_a_changed_experiment_reruns_only_what_changed(tmp_path: Path) -> None:
    (tmp_path / "tiny.toml").write_text(TINY_BASE)
    path, out = tmp_path / "exp.toml", tmp_path / "out"
    path.write_text(TINY_EXPERIMENT.format(greedy=10))
    run_experiment(path, out=out)
    greedy, random = ["tiny-greedy-s0", "tiny-greedy-s1"], ["tiny-random-s0", "tiny-random-s1"]
    assert _n_eval(out) == dict.fromkeys(greedy + random, 10)
    kept = {r: (out / "runs" / r / "summary.json").stat().st_mtime_ns for r in random}
    path.write_text(TINY_EXPERIMENT.format(greedy=6))  # n_eval 10 -> 6 for greedy only
    run_experiment(path, out=out, limit=1)  # stopped after one run
    assert _n_eval(out) == {greedy[0]: 6, **dict.fromkeys(random, 10)}  # the old one left out
    run_experiment(path, out=out)
    assert _n_eval(out) == {**dict.fromkeys(greedy, 6), **dict.fromkeys(random, 10)}
    assert {r: (out / "runs" / r / "summary.json").stat().st_mtime_ns for r in random} == kept
    for r in greedy:
        settings = json.loads((out / "runs" / r / "settings.json").read_text())
        assert settings["scenario"]["steps"] == 6 and len(settings["settings_sha256"]) == 64
    assert sorted(p.name for p in (out / "runs").iterdir()) == sorted(greedy + random)


def test_an_experiment_folder_being_written_is_refused(tmp_path: Path) -> None:
    from bridge.outputs.folder_lock import LOCK_NAME, OutputFolderError

    (tmp_path / "tiny.toml").write_text(TINY_BASE)
    path, out = tmp_path / "exp.toml", tmp_path / "out"
    path.write_text(TINY_EXPERIMENT.format(greedy=10))
    out.mkdir()
    (out / LOCK_NAME).write_text(f"{os.getppid()}\n")  # a live process holds it
    with pytest.raises(OutputFolderError, match=f"another run \\(pid {os.getppid()}\\)"):
        run_experiment(path, out=out)
    assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]
