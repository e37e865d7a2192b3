"""The schema's errors: one line naming the field path, the value given and what is accepted."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from types import UnionType
from typing import Annotated, Any, Protocol, Union, get_args, get_origin

from pydantic import BaseModel, ValidationError
from pydantic.fields import FieldInfo


class InputError(ValueError):
    """Bad input, refused in one line naming the field or argument, the value and what is accepted.

    Raised for every input a user gives: scenario files, command-line arguments, output folders,
    plug-ins and area files; the CLI prints it and exits 2.
    """


class FieldProblem(ValueError):
    """A check that failed: ``path`` relative to where pydantic raised it ("" = that field)."""

    def __init__(self, path: str, value: Any, accepted: str) -> None:
        super().__init__(f"{path} = {show(value)}: expected {accepted}")
        self.path = path
        self.value = value
        self.accepted = accepted


class VehicleEvent(Protocol):
    """A scheduled event of one vehicle (a ``[[losses]]`` or ``[[flight.failures]]`` entry)."""

    @property
    def vehicle(self) -> int:
        """The vehicle's id."""
        ...

    @property
    def step(self) -> int:
        """The step (>= 1) at which it happens."""
        ...


def check_vehicle_events(
    events: Sequence[VehicleEvent], where: str, n: int, steps: int, once: str
) -> None:
    """Check scheduled events against the team and run: ids ``0..n-1``, one per vehicle, steps.

    ``where`` names the list in messages (``losses``, ``flight.failures``); ``once`` is what
    is accepted when a vehicle appears twice. Raises the schema's field error for the first.
    """
    seen: set[int] = set()
    for i, event in enumerate(events):
        if event.vehicle >= n:
            raise FieldProblem(
                f"{where}[{i}].vehicle", event.vehicle, f"a vehicle id 0..{n - 1}"
            )
        if event.vehicle in seen:
            raise FieldProblem(f"{where}[{i}].vehicle", event.vehicle, once)
        if event.step > steps:
            raise FieldProblem(f"{where}[{i}].step", event.step, f"a step 1..{steps} (steps)")
        seen.add(event.vehicle)


def show(value: Any) -> str:
    """Render a value given in a scenario shortly, TOML-like."""
    try:
        text = json.dumps(value, default=str)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


# ----- turning pydantic errors into one line ---------------------------------------------


def describe_validation_error(err: ValidationError, root: type[BaseModel]) -> str:
    """One line for the first problem pydantic found: field path, value given, what is accepted.

    ``root``: the model validated (field paths start there).
    """
    errors = err.errors(include_url=False)
    first = errors[0]
    loc = _field_loc(tuple(first["loc"]), first["type"], root)
    text = _describe(first, loc, root)
    # a value refused by every member of a union (a number given as text) is one problem
    more = len({_field_loc(tuple(e["loc"]), e["type"], root) for e in errors} - {loc})
    if more:
        text += f" (and {more} more problem{'s' if more > 1 else ''})"
    return text


def _field_loc(loc: tuple[Any, ...], kind: str, root: type[BaseModel]) -> tuple[Any, ...]:
    """Drop pydantic's union-member tags (``float``, ``int``, ``str``, ...) from ``loc``.

    Keeps list indices, the schema's field names and, for an unknown key, the key itself.
    """
    out: list[Any] = []
    model: type[BaseModel] | None = root
    for k, part in enumerate(loc):
        if isinstance(part, int):
            out.append(part)
        elif model is not None and part in model.model_fields:
            out.append(part)
            model = _inner_model(model.model_fields[part].annotation)
        elif kind == "extra_forbidden" and k == len(loc) - 1:
            out.append(part)
    return tuple(out)


def _describe(error: Mapping[str, Any], loc: tuple[Any, ...], root: type[BaseModel]) -> str:
    """Describe one pydantic error at ``loc`` (a field problem, an unknown key, a type)."""
    kind = error["type"]
    ctx = error.get("ctx") or {}
    problem = ctx.get("error")
    if isinstance(problem, FieldProblem):
        prefix = _path(loc)
        path = ".".join(part for part in (prefix, problem.path) if part)
        return f"{path} = {show(problem.value)}: expected {problem.accepted}"
    path = _path(loc)
    if kind == "extra_forbidden":
        parent = _model_at(loc[:-1], root)
        keys = ", ".join(parent.model_fields) if parent is not None else "?"
        return f"{path} = {show(error['input'])}: unknown key; accepted keys here: {keys}"
    accepted = _accepted(loc, root) or error["msg"]
    if kind == "missing":
        return f"{path}: required key missing; expected {accepted}"
    return f"{path} = {show(error['input'])}: expected {accepted}"


def _path(loc: tuple[Any, ...]) -> str:
    """``('team', 'starts', 3, 'x')`` -> ``team.starts[3].x``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _model_at(loc: tuple[Any, ...], root: type[BaseModel]) -> type[BaseModel] | None:
    """Find the schema model reached by following field names in ``loc`` from the root."""
    model: type[BaseModel] | None = root
    for part in loc:
        if isinstance(part, int):
            continue
        if model is None or part not in model.model_fields:
            return None
        model = _inner_model(model.model_fields[part].annotation)
    return model


def _field_info(loc: tuple[Any, ...], root: type[BaseModel]) -> FieldInfo | None:
    """Find the field reached by ``loc`` (list indices skipped), or None."""
    names = [p for p in loc if isinstance(p, str)]
    if not names:
        return None
    model = _model_at(tuple(names[:-1]), root)
    if model is None:
        return None
    return model.model_fields.get(names[-1])


def _accepted(loc: tuple[Any, ...], root: type[BaseModel]) -> str | None:
    """Say what a field accepts (its description); for a nested model, its keys."""
    info = _field_info(loc, root)
    if info is None:
        return None
    if info.description:
        return info.description
    model = _inner_model(info.annotation)
    if model is not None:
        return "a table with keys " + ", ".join(model.model_fields)
    return None


def _inner_model(annotation: Any) -> type[BaseModel] | None:
    """Find the BaseModel inside an annotation such as ``X``, ``X | None``, ``tuple[X, ...]``."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    origin = get_origin(annotation)
    if origin in (Union, UnionType, tuple, list) or origin is Annotated:
        for arg in get_args(annotation):
            found = _inner_model(arg)
            if found is not None:
                return found
    return None


def one_line(err: BaseException, limit: int | None = None) -> str:
    """Render an exception's text on one line, cut to ``limit`` characters with "..." if given.

    An exception with no text gives ``"(no message)"``, so a message never ends in a bare colon.
    """
    text = " ".join(str(err).split()) or "(no message)"
    return text if limit is None or len(text) <= limit else text[: limit - 3] + "..."
