"""The layering of docs/architecture.md: planner and flight never import each other, bridge both.

Every import counts, also those inside functions and under ``TYPE_CHECKING``: a cycle or an
upward import hidden behind a lazy import is still one in the design.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("planner", "flight", "bridge")
FORBIDDEN = {"planner": {"flight", "bridge"}, "flight": {"planner", "bridge"}}
BRIDGE_ROOMS: dict[str, frozenset[str]] = {
    "frames": frozenset(),
    "process": frozenset(),
    "config": frozenset(),
    "build": frozenset({"config"}),
    "loop": frozenset({"frames", "config", "build"}),
    "outputs": frozenset({"frames", "process", "config", "build", "loop"}),
    "validation": frozenset({"frames", "config", "build", "loop"}),
    "env": frozenset({"config", "build", "loop"}),
    "views": frozenset({"frames", "outputs", "loop"}),
    "runners": frozenset({"process", "config", "outputs", "build", "loop", "views"}),
    "studies": frozenset({"process", "config", "outputs", "build", "loop", "validation",
                          "runners"}),
    "cli": frozenset({"process", "config", "outputs", "build", "loop", "validation", "views",
                      "runners", "studies"}),
}
"""bridge's rooms (subpackages, or modules such as ``bridge/frames.py``), each with the other rooms
its modules may import (a room's own modules and planner/ and flight/ always). The loop computes
and outputs write what it computed, so outputs sit above the loop. A new room is one line here;
the rooms must form no cycle (:func:`test_bridge_rooms_form_no_cycle`)."""


def module_name(path: Path) -> str:
    """Dotted name of a source file under ROOT (a package's ``__init__`` is the package)."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    """Every module of the three packages by dotted name."""
    return {module_name(f): f for p in PACKAGES for f in sorted((ROOT / p).rglob("*.py"))}


def imported_names(path: Path, name: str) -> set[str]:
    """Absolute dotted names ``path`` (module ``name``) imports anywhere in its body."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(up + ([base] if base else []))
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names)
    return found


def import_graph() -> dict[str, set[str]]:
    """Map each module to the project modules it imports (a name counts as its longest prefix)."""
    mods = modules()
    graph: dict[str, set[str]] = {}
    for name, path in mods.items():
        edges: set[str] = set()
        for target in imported_names(path, name):
            while target and target not in mods:
                target = target.rpartition(".")[0]
            if target and target != name and not name.startswith(target + "."):
                edges.add(target)
        graph[name] = edges
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            w = next(children, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    u = stack.pop()
                    on_stack.discard(u)
                    comp.append(u)
                    if u == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def bridge_room(name: str) -> str | None:
    """Name the room of :data:`BRIDGE_ROOMS` a ``bridge`` module belongs to, or None."""
    parts = name.split(".")
    if parts[0] != "bridge" or len(parts) < 2:
        return None
    return parts[1] if parts[1] in BRIDGE_ROOMS else None


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_package_imports_stay_in_their_layer(package: str) -> None:
    mods = {n: p for n, p in modules().items() if n.split(".")[0] == package}
    assert mods, f"no modules found in {package}/"
    offenders = {
        n: sorted({t.split(".")[0] for t in imported_names(p, n)} & FORBIDDEN[package])
        for n, p in mods.items()
    }
    offenders = {n: bad for n, bad in offenders.items() if bad}
    assert not offenders, f"{package}/ must not import {sorted(FORBIDDEN[package])}: {offenders}"


def test_no_import_cycle_counting_lazy_and_type_checking_imports() -> None:
    found = cycles(import_graph())
    assert not found, "import cycles: " + "; ".join(" <-> ".join(c) for c in found)


def test_cycle_finder_sees_a_cycle_through_three_modules() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert cycles(graph) == [["a", "b", "c"]]


def test_every_bridge_module_is_in_a_room() -> None:
    unknown = sorted(n for n in modules() if n.count(".") and n.startswith("bridge.")
                     and bridge_room(n) is None)
    assert not unknown, (
        f"bridge modules in no room of tests/test_layering.py's BRIDGE_ROOMS: {unknown}; "
        "add their room there, with the rooms it may import"
    )


def test_bridge_rooms_name_only_rooms_and_form_no_cycle() -> None:
    strays = {room: sorted(allowed - set(BRIDGE_ROOMS)) for room, allowed in BRIDGE_ROOMS.items()}
    strays = {room: names for room, names in strays.items() if names}
    assert not strays, f"BRIDGE_ROOMS allows rooms that do not exist: {strays}"
    found = cycles({room: set(allowed) for room, allowed in BRIDGE_ROOMS.items()})
    assert not found, "BRIDGE_ROOMS lets rooms import each other: " + "; ".join(
        " <-> ".join(c) for c in found)


def test_bridge_modules_import_only_the_rooms_their_room_allows() -> None:
    graph = import_graph()
    bad = sorted(
        f"{n} imports {t}, but room {src!r} may import only "
        f"{sorted(BRIDGE_ROOMS[src]) or 'no other room'}"
        for n, targets in graph.items()
        if (src := bridge_room(n)) is not None
        for t in targets
        if (dst := bridge_room(t)) is not None and dst != src and dst not in BRIDGE_ROOMS[src]
    )
    assert not bad, "bridge imports outside BRIDGE_ROOMS:\n" + "\n".join(bad)
