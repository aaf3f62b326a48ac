"""Document files (JSON or YAML, chosen by the file's extension): the format check and the bytes.

Kept apart from the writers of what goes into them (:mod:`pincal.report.parameters`),
so that checking an option's file name before any work imports no writer.
"""

from __future__ import annotations

import os
from pathlib import Path

from pincal.errors import OutputError


def check_document_path(path: str | os.PathLike, flag: str = "") -> str:
    """The format (``"json"`` or ``"yaml"``) that ``path``'s extension asks for."""
    suffix = Path(path).suffix.lower()
    if suffix == ".json":
        return "json"
    if suffix in (".yaml", ".yml"):
        return "yaml"
    where = f"{flag} {path}" if flag else str(path)
    raise OutputError(f"{where}: unknown format '{suffix}': use .json, .yaml or .yml")


def document_bytes(document: dict, path: str | os.PathLike) -> bytes:
    """``document`` as YAML (``.yaml``/``.yml``) or strict JSON (``.json``, see :mod:`pincal.io.strict_json`)."""
    if check_document_path(path) == "json":
        from pincal.io.strict_json import strict_json

        return strict_json(document).encode("utf-8")
    import yaml

    return yaml.safe_dump(document, sort_keys=False, default_flow_style=None, width=100).encode("utf-8")
