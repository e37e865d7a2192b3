"""A scenario's raw data before validation: the nesting bound, and the steps override.

Both work on the parsed TOML/JSON tables, so a file nested too deep is refused before pydantic
walks it, and a shorter run drops the events scheduled after its end instead of refusing them.
"""

from __future__ import annotations

from typing import Any

from bridge.config.limits import MAX_DEPTH


def too_deep(data: Any, limit: int = MAX_DEPTH) -> str | None:
    """Find the key path of the first value nested deeper than ``limit`` levels (iteratively)."""
    stack: list[tuple[Any, str, int]] = [(data, "", 0)]
    while stack:
        value, where, depth = stack.pop()
        if depth > limit:
            return where or "(top level)"
        if isinstance(value, dict):
            stack.extend(
                (v, f"{where}.{k}" if where else str(k), depth + 1) for k, v in value.items()
            )
        elif isinstance(value, list | tuple):
            stack.extend((v, f"{where}[{i}]", depth + 1) for i, v in enumerate(value))
    return None


def with_steps(data: dict[str, Any], steps: int) -> dict[str, Any]:
    """Set the search's length, dropping scheduled events (losses, failures) after the new end.

    With ``[learning]`` the search is the protocol's evaluation phase, so ``learning.n_eval``
    is set as well.
    """
    out = dict(data, steps=steps)
    learning = out.get("learning")
    if isinstance(learning, dict):
        out["learning"] = dict(learning, n_eval=steps)

    def keep(events: Any) -> Any:
        if not isinstance(events, list | tuple) or not isinstance(steps, int):
            return events  # left for the schema to refuse with the field named
        return [e for e in events if not (isinstance(e, dict) and _late(e.get("step"), steps))]

    if "losses" in out:
        out["losses"] = keep(out["losses"])
    flight = out.get("flight")
    if isinstance(flight, dict) and "failures" in flight:
        out["flight"] = dict(flight, failures=keep(flight["failures"]))
    return out


def _late(step: Any, steps: int) -> bool:
    """Whether an event's ``step`` is an integer after the last step."""
    return isinstance(step, int) and not isinstance(step, bool) and step > steps
