"""Reading input files within bounds: regular files only, size and nesting caps, one-line errors.

Scenario files, experiment files and the tables they point to are read here, so that no input
(``/dev/zero``, a FIFO, a folder, a huge or deeply nested file) can hang, exhaust memory or
end in a traceback.
"""

from __future__ import annotations

import json
import stat
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bridge.config.errors import one_line
from bridge.config.limits import MAX_DEPTH, MAX_SCENARIO_BYTES, show_bytes

SHORT = 120
"""Characters of a reader's error kept in a refusal of a file (the rest is the reader's detail)."""


def read_document(
    path: Path, *, noun: str, holding: str, error: type[Exception],
    limit: int = MAX_SCENARIO_BYTES,
) -> dict[str, Any]:
    """Read a TOML (or ``.json``) file of at most ``limit`` bytes into a table of keys.

    ``noun`` names the file in messages ("scenario", "experiment"), ``holding`` what it should
    hold ("a TOML or JSON scenario"); every problem raises ``error`` with one line.
    """
    if not path.exists():
        raise error(f"{path}: no such {noun} file")
    check_regular(path, limit, lambda accepted: error(f"{path}: expected {accepted} holding "
                                                      f"{holding}"))
    try:
        text = read_bounded(path, limit).decode("utf-8")
    except OSError as err:
        raise error(f"{path}: cannot read the {noun} file ({err.strerror})") from None
    except UnicodeDecodeError as err:
        raise error(
            f"{path}: not a text file (byte {err.start} is not UTF-8); expected {holding}"
        ) from None
    except ValueError as err:
        raise error(f"{path}: {err}") from None
    try:
        data = json.loads(text) if path.suffix.lower() == ".json" else tomllib.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as err:
        raise error(
            f"{path}: not valid {path.suffix.lstrip('.').upper()}: {one_line(err, SHORT)}"
        ) from None
    except RecursionError:
        raise error(
            f"{path}: {deep_line(text)}: nested too deep to read; expected at most {MAX_DEPTH} "
            "levels of tables and lists"
        ) from None
    if not isinstance(data, dict):
        raise error(f"{path}: expected a table of keys at the top level")
    return data


def check_regular(path: Path, limit: int, problem: Callable[[str], Exception]) -> None:
    """Refuse what is not a regular file of at most ``limit`` bytes (a FIFO, /dev/zero, a dir)."""
    try:
        info = path.stat()
    except OSError as err:
        raise problem(f"a readable file ({err.strerror})") from None
    if not stat.S_ISREG(info.st_mode):
        kind = "a folder" if stat.S_ISDIR(info.st_mode) else "not a regular file"
        raise problem(f"a regular file ({path} is {kind})")
    if info.st_size > limit:
        size = show_bytes(info.st_size)
        raise problem(f"a file of at most {show_bytes(limit)} ({path} has {size})")


def read_bounded(path: Path, limit: int) -> bytes:
    """Read a regular file of at most ``limit`` bytes (checked again while reading)."""
    with path.open("rb") as f:
        data = f.read(limit + 1)
    if len(data) > limit:
        raise ValueError(f"{path} grew beyond {show_bytes(limit)} while read")
    return data


def deep_line(text: str) -> str:
    """Name where brackets nest deepest in a file's text: the key opening that line, its number.

    A rough scan (quotes on one line are skipped) for the message of a file too deep to parse.
    """
    depth, deepest, line_no, key = 0, -1, 1, "(top level)"
    where = key
    for number, line in enumerate(text.splitlines(), start=1):
        quote = ""
        for ch in line:
            if quote:
                quote = "" if ch == quote else quote
            elif ch in "\"'":
                quote = ch
            elif ch in "[{":
                depth += 1
            elif ch in "]}":
                depth -= 1
            if depth > deepest:
                deepest, line_no = depth, number
                where = line.split("=", 1)[0].strip(" [{\t") if "=" in line else key
    return f"{shorten(where) or '(top level)'} (line {line_no})"


def shorten(where: str) -> str:
    """Cut a key path to its first 60 characters."""
    return where if len(where) <= 60 else where[:57] + "..."

