"""Robots pincal knows beyond example-robot-data: descriptions and default tool frames.

The data lives in the repository's ``robots/`` folder, installed as the
package ``pincal.robots``.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path


@lru_cache(maxsize=1)
def _folder() -> Path:
    """The installed ``pincal.robots`` folder (files on disk: the URDFs are handed to Pinocchio by path).

    Its module's path, not ``importlib.resources``: the same folder, without
    the import that costs every command more than reading the file.
    """
    import pincal.robots

    return Path(pincal.robots.__file__).parent


@lru_cache(maxsize=1)
def _defaults() -> dict[str, dict]:
    text = (_folder() / "defaults.json").read_text(encoding="utf-8")
    return {name: entry for name, entry in json.loads(text).items() if not name.startswith("_")}


def default_tool_frame(robot: str) -> str | None:
    """The default tool frame of a known robot name, else None."""
    entry = _defaults().get(robot)
    return entry.get("tool_frame") if entry else None


def catalogue_urdf(robot: str) -> Path | None:
    """The URDF shipped in ``robots/`` for ``robot``, else None."""
    entry = _defaults().get(robot)
    if not entry or "urdf" not in entry:
        return None
    return _folder() / entry["urdf"]


def ur_model(robot: str) -> str | None:
    """The UR model (``"ur5e"``...) of a robot of the catalogue laid out as ur_description does, else None."""
    entry = _defaults().get(robot)
    return entry.get("ur_model") if entry else None
