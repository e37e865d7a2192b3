"""Strategy plug-ins: built in bridge.build, used by run and experiments, one-line errors."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from bridge.build import PluginError, build_search
from bridge.cli.main import main
from bridge.config.scenario import InputError, scenario_from_dict
from bridge.studies.experiment import run_experiment
from planner.simulation import run_search

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = "examples.plugins.straight_bias:StraightBias"


@pytest.fixture(autouse=True)
def examples_importable(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make the example plug-ins importable as ``examples.plugins...`` (repository root)."""
    monkeypatch.syspath_prepend(str(ROOT))


def scenario(strategy: dict, steps: int = 25) -> dict:
    return {"name": "plug", "seed": 1, "steps": steps, "area": {"lx": 6, "ly": 5},
            "sensor": {"eta": 0.5, "C": 0.02}, "team": {"count": 3, "layout": "south-edge"},
            "strategy": strategy}


def search(data: dict) -> list[float]:
    parts = build_search(scenario_from_dict(data))
    return [r.certainty for r in run_search(parts.team, parts.z_prior, parts.strategy,
                                            parts.params, parts.rng, parts.steps)]


def test_plugin_with_no_bonus_is_greedy() -> None:
    plugin = {"kind": "plugin", "plugin": EXAMPLE, "settings": {"bonus": 0.0}}
    assert search(scenario(plugin)) == search(scenario({"kind": "greedy"}))


def test_plugin_runs_in_uavsearch_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "plug.toml"
    path.write_text(
        'name = "plug"\nsteps = 20\n[area]\nlx = 6\nly = 5\n[sensor]\neta = 0.5\nC = 0.02\n'
        '[team]\ncount = 3\nlayout = "south-edge"\n[strategy]\nkind = "plugin"\n'
        f'plugin = "{EXAMPLE}"\n[strategy.settings]\nbonus = 0.1\n')
    assert main(["run", str(path), "--out", str(tmp_path / "run"), "--quiet", "--no-plots"]) == 0
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == "complete" and summary["final_certainty"] > 0.5


def test_plugin_runs_in_an_experiment(tmp_path: Path) -> None:
    base = tmp_path / "base.toml"
    base.write_text('name = "base"\nsteps = 20\n[area]\nlx = 6\nly = 5\n[sensor]\neta = 0.5\n'
                    'C = 0.02\n[team]\ncount = 3\nlayout = "south-edge"\n[strategy]\n'
                    'kind = "greedy"\n')
    exp = tmp_path / "exp.toml"
    exp.write_text(
        'name = "plugexp"\nreport = "paper"\nbases = ["base.toml"]\nseeds = 2\nworkers = 1\n'
        '[[variants]]\nname = "greedy"\n'
        '[[variants]]\nname = "bias"\n'
        f'set = {{ strategy = {{ kind = "plugin", plugin = "{EXAMPLE}", '
        'settings = { bonus = 0.1 } } }\n')
    out = run_experiment(exp, out=tmp_path / "out")
    with (out / "runs.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert sorted(r["mode"] for r in rows) == ["greedy", "greedy", "plugin-StraightBias",
                                               "plugin-StraightBias"]


@pytest.mark.parametrize(("plugin", "settings", "needle"), [
    ("no_such_module_xyz:F", {}, "cannot import no_such_module_xyz"),
    ("examples.plugins.straight_bias:Nope", {}, "has no callable Nope"),
    (EXAMPLE, {"bonus": -1.0}, "ValueError: bonus must be a number >= 0"),
    (EXAMPLE, {"bonsu": 1.0}, "TypeError"),
])
def test_plugin_build_errors_are_one_line(plugin: str, settings: dict, needle: str) -> None:
    data = scenario({"kind": "plugin", "plugin": plugin, "settings": settings})
    with pytest.raises(InputError) as err:
        build_search(scenario_from_dict(data))
    text = str(err.value)
    assert "\n" not in text and plugin in text and needle in text


def test_plugin_faults_while_deciding_name_it(monkeypatch: pytest.MonkeyPatch) -> None:
    from examples.plugins import straight_bias

    def broken(self: object, ctx: object, state: object, rng: object) -> np.ndarray:
        raise KeyError("boom")

    monkeypatch.setattr(straight_bias.StraightBias, "decide", broken)
    with pytest.raises(PluginError, match=f"strategy plugin {EXAMPLE} failed in decide: KeyError"):
        search(scenario({"kind": "plugin", "plugin": EXAMPLE}))
    monkeypatch.setattr(straight_bias.StraightBias, "decide",
                        lambda self, ctx, state, rng: np.zeros(ctx.n, dtype=np.int64))
    with pytest.raises(PluginError, match="chose move 0 for vehicle"):
        search(scenario({"kind": "plugin", "plugin": EXAMPLE}))


def test_plugin_settings_refused_without_plugin_kind() -> None:
    with pytest.raises(InputError, match=r"strategy\.plugin"):
        scenario_from_dict(scenario({"kind": "plugin"}))
    with pytest.raises(InputError, match=r"strategy\.settings"):
        scenario_from_dict(scenario({"kind": "greedy", "settings": {"a": 1}}))


def test_env_policy_adapter_runs_a_policy_as_a_plugin() -> None:
    policy = "examples.plugins.straight_bias:random_policy"
    plugin = {"kind": "plugin", "plugin": "bridge.env:PolicyStrategy",
              "settings": {"policy": policy, "window": 5}}
    certainty = search(scenario(plugin))
    assert len(certainty) == 26 and certainty == sorted(certainty)


@pytest.mark.parametrize(("policy", "why"), [
    ("os:system", "builtin_function_or_method"), ("subprocess:Popen", "type"),
    ("json:dumps", "dumps(obj, *, skipkeys")])
def test_env_policy_adapter_refuses_what_is_not_a_policy_before_calling_it(
    policy: str, why: str
) -> None:
    plugin = {"kind": "plugin", "plugin": "bridge.env:PolicyStrategy",
              "settings": {"policy": policy}}
    with pytest.raises(InputError, match=r"strategy\.plugin") as info:
        search(scenario(plugin))
    assert "expected 'package.module:function' with (obs, agent, rng)" in str(info.value)
    assert why in str(info.value)


def installed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, points: dict[str, str]) -> None:
    """Install a tiny distribution (a dist-info with entry points) on ``sys.path``."""
    info = tmp_path / "site" / "uavsearch_demo_plugins-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: uavsearch-demo-plugins\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        "[uavsearch.strategies]\n" + "".join(f"{k} = {v}\n" for k, v in points.items()))
    monkeypatch.syspath_prepend(str(tmp_path / "site"))


def test_an_installed_plugin_runs_by_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from bridge.build import strategy_label
    from bridge.config.plugins import installed_plugins

    installed(tmp_path, monkeypatch, {"straight-bias": EXAMPLE})
    assert installed_plugins()["straight-bias"] == EXAMPLE
    data = scenario({"kind": "plugin", "plugin": "straight-bias", "settings": {"bonus": 0.0}})
    assert search(data) == search(scenario({"kind": "greedy"}))
    assert strategy_label(scenario_from_dict(data)) == "plugin-straight-bias"


@pytest.mark.parametrize(("plugin", "needle"), [
    ("no-such-plugin", "no installed strategy plug-in of that name (entry points of group "
                       "uavsearch.strategies: broken, straight-bias)"),
    ("broken", "cannot load no_such_module_xyz:F (ModuleNotFoundError"),
])
def test_installed_plugin_errors_are_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, plugin: str, needle: str
) -> None:
    installed(tmp_path, monkeypatch, {"straight-bias": EXAMPLE, "broken": "no_such_module_xyz:F"})
    with pytest.raises(InputError) as err:
        build_search(scenario_from_dict(scenario({"kind": "plugin", "plugin": plugin})))
    text = str(err.value)
    assert "\n" not in text and text.startswith(f"strategy.plugin = {plugin!r}: ")
    assert needle in text


@pytest.mark.parametrize("plugin", ["os:system", "subprocess:Popen", "builtins:eval",
                                    "examples.plugins.straight_bias:random_policy"])
def test_an_import_path_that_is_no_strategy_class_is_refused_uncalled(
    monkeypatch: pytest.MonkeyPatch, plugin: str
) -> None:
    import builtins
    import os
    import subprocess

    calls: list[object] = []
    monkeypatch.setattr(os, "system", lambda *a, **k: calls.append(a))
    monkeypatch.setattr(builtins, "eval", lambda *a, **k: calls.append(a))
    monkeypatch.setattr(subprocess.Popen, "__init__", lambda *a, **k: calls.append(a))
    data = scenario({"kind": "plugin", "plugin": plugin, "settings": {"command": "true"}})
    with pytest.raises(InputError) as err:
        build_search(scenario_from_dict(data))
    text = str(err.value)
    assert "\n" not in text and text.startswith(f"strategy.plugin = {plugin!r}: ")
    assert "not a strategy factory" in text and calls == []
