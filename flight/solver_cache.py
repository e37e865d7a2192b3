"""NLP solvers compiled by CasADi's JIT (gcc) and kept on disk, so each is compiled only once.

A compiled solver evaluates its functions (cost, constraints, their derivatives) as C instead
of CasADi's virtual machine: on the paper scenario's replans about 25 % less solve CPU, with
bit-identical solutions (the same IEEE operations in the same order; gcc at ``-O1`` without
``-march`` contracts nothing into FMA). Compiling costs about 4 s of gcc CPU per problem, more
than a short run's solves save, so the compiled solver is saved beside its library under
:func:`cache_dir`, named by a hash of everything it is built from (the NLP expression itself,
the plugin, its options, the CasADi version): a new process loads it in milliseconds, and a
changed problem gets a new file rather than a stale solver.
Where the compiler does not work, the solver is built uncompiled (a warning says so once).
CasADi writes sources to the working folder: that is a scratch folder of the process here.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import hashlib
import json
import os
import shutil
import tempfile
import warnings
from pathlib import Path
from typing import Any

import casadi as ca


def jit_options(folder: Path) -> dict[str, Any]:
    """Options that make ``nlpsol`` compile its functions with gcc into a library in ``folder``.

    The saved solver links that library (``jit_serialize = "link"``, loaded in place, read
    only, so processes loading it together do not race); ``cleanup`` off keeps it there.
    ``jit_cleanup`` off: CasADi would remove its sources as the interpreter ends, after the
    scratch folder holding them is gone, and warn that it could not.
    """
    return {
        "jit": True,
        "compiler": "shell",
        "jit_options": {
            "flags": ["-O1"], "verbose": False, "directory": f"{folder}/", "cleanup": False
        },
        "jit_serialize": "link",
        "jit_cleanup": False,
    }


_WARNED: list[str] = []


def cache_dir() -> Path:
    """Folder of the compiled solvers: ``$UAVSEARCH_CACHE_DIR``, else the user cache folder."""
    env = os.environ.get("UAVSEARCH_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "uavsearch" / "ocp"


def solver_key(name: str, plugin: str, nlp: dict[str, ca.SX], options: dict[str, Any]) -> str:
    """Hash (hex) of what a solver is built from: the NLP expression, plugin, options, CasADi."""
    expr = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
    h = hashlib.sha256()
    h.update(f"{ca.CasadiMeta.version()}|{name}|{plugin}|".encode())
    h.update(json.dumps(options, sort_keys=True, default=str).encode())
    h.update(expr.serialize().encode())
    return h.hexdigest()[:32]


def compiled_nlpsol(
    name: str, plugin: str, nlp: dict[str, ca.SX], options: dict[str, Any], folder: Path
) -> ca.Function:
    """Return ``ca.nlpsol(name, plugin, nlp, options)`` compiled, from ``folder`` if built before.

    A missing file is compiled and written atomically (workers starting together may both
    compile; the last rename wins, and both files are the same solver).
    """
    path = folder.resolve() / f"{name}-{solver_key(name, plugin, nlp, options)}.casadi"
    with contextlib.chdir(_scratch()):
        solver = _load_or_compile(path, name, plugin, nlp, options)
    for stub in path.parent.glob("jit_tmp*.c"):  # empty sources each load leaves, never read
        with contextlib.suppress(OSError):
            if stub.stat().st_size == 0:
                stub.unlink()
    return solver


@functools.cache
def _scratch() -> str:
    """Make the process's scratch folder for CasADi's sources, removed at exit."""
    folder = tempfile.mkdtemp(prefix="uavsearch-jit-")
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    return folder


def _load_or_compile(
    path: Path, name: str, plugin: str, nlp: dict[str, ca.SX], options: dict[str, Any]
) -> ca.Function:
    """Load the solver at ``path`` (absolute), else compile it and save it there."""
    if path.exists():
        try:
            return ca.Function.load(str(path))
        except RuntimeError:  # a truncated or foreign file: build it again
            path.unlink(missing_ok=True)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        solver = ca.nlpsol(name, plugin, nlp, options | jit_options(path.parent))
    except RuntimeError as err:  # no working C compiler: solve uncompiled
        if not _WARNED:
            _WARNED.append(str(err))
            warnings.warn(f"CasADi could not compile the trajectory solver, solving it "
                          f"uncompiled: {str(err).splitlines()[0]}", RuntimeWarning,
                          stacklevel=2)  # fmt: skip
        return ca.nlpsol(name, plugin, nlp, options)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    os.close(fd)
    try:
        solver.save(tmp)
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)
    return solver
