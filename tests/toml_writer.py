"""Write parsed scenarios back as TOML, for tests that mutate shipped ones (tomllib only reads)."""

from __future__ import annotations

import json
import math
from typing import Any


def toml_value(value: Any) -> str:
    """Write a Python value as TOML: booleans, numbers (inf, nan), strings, arrays, tables."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {toml_value(v)}"
                               for k, v in value.items()) + "}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return str(value)


def dump_toml(table: dict[str, Any], where: str = "") -> str:
    """Write a parsed scenario back as TOML: scalars and arrays first, then each sub-table."""
    lines = [f"{json.dumps(str(k))} = {toml_value(v)}" for k, v in table.items()
             if not isinstance(v, dict)]
    for key, sub in table.items():
        if isinstance(sub, dict):
            name = f"{where}.{json.dumps(str(key))}" if where else json.dumps(str(key))
            lines += [f"[{name}]", dump_toml(sub, name)]
    return "\n".join(lines) + "\n"
