"""Which JSBSim models there are: folder listings only, without importing ``jsbsim``.

Reading a scenario checks its model names against these lists, and must stay cheap: the
bundled models are found through the ``jsbsim`` package's location
(:func:`importlib.util.find_spec`, which does not import it), the folder
``jsbsim.get_default_root_dir()`` names.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path


def bundled_aircraft_dir() -> Path:
    """Folder of the aircraft models shipped with the ``jsbsim`` package (not imported)."""
    spec = importlib.util.find_spec("jsbsim")
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError("the jsbsim package is not installed")
    return Path(next(iter(spec.submodule_search_locations))) / "aircraft"


def available_models(aircraft_dir: str | os.PathLike[str] | None = None) -> list[str]:
    """Model names (``<name>/<name>.xml``) in ``aircraft_dir``, or bundled if None; sorted."""
    root = Path(aircraft_dir) if aircraft_dir is not None else bundled_aircraft_dir()
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir() if (p / f"{p.name}.xml").is_file())


def has_model(model: str, aircraft_dir: str | os.PathLike[str] | None = None) -> bool:
    """Whether ``model`` is one of :func:`available_models` (one file check, not a listing)."""
    if model in ("", ".", "..") or "/" in model or os.sep in model:
        return False  # never the name of a folder entry
    root = Path(aircraft_dir) if aircraft_dir is not None else bundled_aircraft_dir()
    return (root / model / f"{model}.xml").is_file()
