"""Experiment files: their schema, and the runs (scenarios x variants x grid x seeds) they give.

The file's keys are described in :mod:`bridge.studies.experiment` and docs/experiments.md;
:func:`load_experiment` refuses a bad file in one line naming the field, the value and what is
accepted, and :func:`expand` resolves every run's scenario before anything runs.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_args

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    StrictInt,
    StrictStr,
    ValidationError,
)

from bridge.config.files import read_document
from bridge.config.scenario import InputError, load_scenario, scenario_from_dict

ReportKind = Literal["paper", "communication", "flyability"]
REPORTS: tuple[str, ...] = get_args(ReportKind)
"""Accepted values of an experiment file's ``report`` key: the paper's claims
(:mod:`bridge.studies.report`), degradation with radio range and loss
(:mod:`bridge.studies.communication_report`), or, for flown experiments, flyability
(:mod:`bridge.studies.flyability`)."""

ACCEPTED = {"report": "one of " + ", ".join(f'"{r}"' for r in REPORTS)}
"""What a key accepts, for the keys whose one-line error says it in words."""

COMMUNICATION_KEYS = ("communication.range_cells", "communication.loss")
"""Scenario keys every run of an experiment with the communication report varies."""


class ExperimentError(InputError):
    """An experiment file the schema refuses; one-line message naming field and value."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Variant(_Model):
    """``[[variants]]``: a named set of scenario overrides."""

    name: StrictStr = Field(
        pattern=r"^[A-Za-z0-9._-]+$", description="a name of letters, digits, . _ -"
    )
    set: dict[str, Any] = Field(default_factory=dict, description="a table of dotted key = value")


class ExperimentSpec(_Model):
    """A whole experiment file, validated."""

    name: StrictStr = Field(
        pattern=r"^[A-Za-z0-9._-]+$", description="a name of letters, digits, . _ -"
    )
    description: StrictStr = ""
    bases: tuple[StrictStr, ...] = Field(min_length=1, description="a list of scenario files")
    seeds: StrictInt | tuple[StrictInt, ...] = Field(
        default=10, description="a number of seeds n (0..n-1) or a list of seeds"
    )
    workers: StrictInt | None = Field(default=None, ge=1, description="an integer >= 1")
    threads: StrictInt = Field(default=1, ge=1, description="torch threads per run, >= 1")
    grid: dict[str, list[Any]] = Field(default_factory=dict, description="dotted key = [values]")
    variants: tuple[Variant, ...] = Field(default=(Variant(name="base"),))
    flown: StrictBool = Field(
        default=False, description="true (fly every run with JSBSim) or false (grid only)"
    )
    report: ReportKind = Field(
        description="the report written at the end (:data:`REPORTS`)"
    )

    @property
    def seed_list(self) -> list[int]:
        """The seeds to run."""
        if isinstance(self.seeds, int):
            return list(range(self.seeds))
        return list(self.seeds)


@dataclass(frozen=True)
class RunSpec:
    """One run of an experiment: a fully resolved scenario (as a dict) and its identity."""

    run_id: str
    base: str
    variant: str
    seed: int
    params: dict[str, Any]
    scenario: dict[str, Any]
    base_dir: str
    threads: int = 1
    flown: bool = False

    @property
    def settings_hash(self) -> str:
        """SHA-256 of the resolved scenario (canonical JSON) and, when flown, that it is."""
        settings = {"flown": True, "scenario": self.scenario} if self.flown else self.scenario
        text = json.dumps(settings, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode("utf-8")).hexdigest()


def load_experiment(path: str | Path) -> ExperimentSpec:
    """Read and validate an experiment file; raises ExperimentError with a one-line message."""
    path = Path(path)
    data = read_document(path, noun="experiment", holding="a TOML experiment file",
                         error=ExperimentError)
    try:
        spec = ExperimentSpec.model_validate(data)
    except ValidationError as err:
        first = err.errors(include_url=False)[0]
        where = ".".join(str(p) for p in first["loc"])
        expected = f"; expected {ACCEPTED[where]}" if where in ACCEPTED else ""
        if first["type"] == "missing":  # the input is the whole enclosing table: not shown
            raise ExperimentError(f"{path}: {where}: required key missing{expected}") from None
        msg = f"expected {ACCEPTED[where]}" if where in ACCEPTED else first["msg"]
        raise ExperimentError(f"{path}: {where} = {first.get('input')!r}: {msg}") from None
    check_report(spec, path)
    return spec


def check_report(spec: ExperimentSpec, path: Path) -> None:
    """Refuse a ``report`` the experiment's runs cannot give, in one line naming the field.

    The flyability report is the flown experiments' (and only theirs); the communication
    report needs every run to set ``communication.range_cells`` and ``communication.loss``.
    """
    where = f"{path}: report = {spec.report!r}"
    if spec.flown != (spec.report == "flyability"):
        raise ExperimentError(
            f"{where}: a {'flown' if spec.flown else 'grid-only'} experiment (flown = "
            f"{str(spec.flown).lower()}) expects report = "
            + ('"flyability"' if spec.flown else '"paper" or "communication"'))
    if spec.report == "communication":
        missing = [k for k in COMMUNICATION_KEYS if k not in spec.grid
                   and not all(k in v.set for v in spec.variants)]
        if missing:
            raise ExperimentError(f"{where}: expects every run to vary {missing[0]} (a [grid] "
                                  "key, or set by every variant)")


def set_path(data: dict[str, Any], dotted: str, value: Any) -> None:
    """Set ``data["a"]["b"] = value`` for ``dotted = "a.b"``, creating tables on the way."""
    parts = dotted.split(".")
    node = data
    for part in parts[:-1]:
        child = node.get(part)
        if child is None:
            child = {}
            node[part] = child
        if not isinstance(child, dict):
            raise ExperimentError(f"{dotted}: {part} is not a table in the scenario")
        node = child
    node[parts[-1]] = value


def _slug(value: Any) -> str:
    """Short file-name-safe rendering of a parameter value."""
    text = json.dumps(value, sort_keys=True) if isinstance(value, dict | list) else str(value)
    keep = "".join(c if c.isalnum() or c in "._-" else "_" for c in text)
    return keep[:40]


def _superseded(key: str, overrides: Mapping[str, Any]) -> bool:
    """Whether a variant's overrides set ``key`` itself or a table holding it."""
    return any(key == k or key.startswith(k + ".") for k in overrides)


def expand(spec: ExperimentSpec, experiment_dir: Path) -> list[RunSpec]:
    """All runs of the experiment, in a fixed order; raises InputError for a bad override."""
    runs: list[RunSpec] = []
    seen: set[str] = set()
    keys = sorted(spec.grid)
    combos = list(itertools.product(*(spec.grid[k] for k in keys))) if keys else [()]
    for base in spec.bases:
        base_path = (experiment_dir / base).resolve()
        scenario = load_scenario(base_path)
        base_data = scenario.dump(mode="json")
        for variant in spec.variants:
            for combo in combos:
                live = [k for k in keys if not _superseded(k, variant.set)]
                params = {k: v for k, v in zip(keys, combo, strict=True) if k in live}
                params.update(variant.set)
                for seed in spec.seed_list:
                    data = json.loads(json.dumps(base_data))
                    for key, value in params.items():
                        set_path(data, key, value)
                    data["seed"] = seed
                    grid_part = "-".join(f"{k.split('.')[-1]}{_slug(params[k])}" for k in live)
                    run_id = "-".join(
                        p for p in (scenario.name, variant.name, grid_part, f"s{seed}") if p
                    )
                    if run_id in seen:
                        continue
                    seen.add(run_id)
                    checked = scenario_from_dict(data, source=run_id, base_dir=base_path.parent)
                    runs.append(
                        RunSpec(
                            run_id=run_id,
                            base=scenario.name,
                            variant=variant.name,
                            seed=seed,
                            params=params,
                            scenario=checked.dump(mode="json"),
                            base_dir=str(base_path.parent),
                            threads=spec.threads,
                            flown=spec.flown,
                        )
                    )
    return runs
