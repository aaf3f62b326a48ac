"""The real data sets shipped with pincal: the repository's ``data/`` folder, installed as ``pincal.data``.

In a checkout they are ``data/*.csv``; in an installed wheel they are inside
the package, wherever pip put it. :func:`shipped_data` finds them in both, so
that ``pincal data talos.csv`` (and the guides' commands built on it) work on
any installation. Their sources, licences and caveats are in ``README.md``
beside them.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from pincal.errors import DataError

__all__ = ["shipped_data", "shipped_data_names"]


def shipped_data_names() -> tuple[str, ...]:
    """The shipped files (measurement sets, their README and licences), sorted."""
    folder = resources.files("pincal.data")
    return tuple(sorted(entry.name for entry in folder.iterdir()
                        if entry.is_file() and entry.name.endswith((".csv", ".md", ".txt", ".urdf"))))


def shipped_data(name: str) -> Path:
    """The path of the shipped file ``name`` (``"talos.csv"``, ``"README.md"``).

    Raises:
        DataError: No such file is shipped (the message lists those that are).
    """
    names = shipped_data_names()
    if name not in names:
        raise DataError(f"no shipped data set {name!r} (shipped: {', '.join(n for n in names if n.endswith('.csv'))})")
    return Path(str(resources.files("pincal.data").joinpath(name)))
