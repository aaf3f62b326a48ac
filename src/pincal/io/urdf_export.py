"""Write calibrated joint origins back into the user's own URDF file.

The file is edited, not regenerated: the new origins are spliced into its
text (:mod:`pincal.io.urdf_text`), the edited text is parsed back and
checked to hold exactly the intended origins, and the output appears
atomically, never over the source.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import pinocchio

from pincal.errors import OutputError
from pincal.io.files import same_file, write_atomically
from pincal.io.urdf_document import UrdfDocument
from pincal.io.urdf_text import patch_joint_origins, rotation_to_rpy

__all__ = [
    "corrected_urdf_bytes",
    "patch_joint_origins",
    "read_joint_origins",
    "rotation_to_rpy",
    "write_corrected_urdf",
    "write_patched_urdf",
]


def read_joint_origins(urdf_path: str | Path) -> dict[str, pinocchio.SE3]:
    """Each joint's ``<origin>`` as an SE3, parent link frame -> joint frame.

    A missing ``<origin>`` or a missing ``xyz``/``rpy`` attribute is zero.
    Only joints that are direct children of ``<robot>`` are read.
    """
    return dict(UrdfDocument.read(urdf_path).joint_origins)


def write_corrected_urdf(
    source_path: str | Path,
    out_path: str | Path,
    origins: Mapping[str, pinocchio.SE3],
) -> None:
    """Write a copy of ``source_path`` with the given joint origins to ``out_path``.

    The output appears atomically: it is written to a temporary file in the
    same directory and renamed, so a failure never leaves a partial file. The
    source is never modified; asking to overwrite it raises ``OutputError``.
    """
    write_patched_urdf(UrdfDocument.read(source_path), out_path, origins)


def write_patched_urdf(document: UrdfDocument, out_path: str | Path, origins: Mapping[str, pinocchio.SE3]) -> None:
    """Write ``document`` (as read, not read again) with the given joint origins to ``out_path``, atomically."""
    if same_file(document.source, out_path):
        raise OutputError(f"{out_path}: refusing to overwrite the source URDF {document.source}")
    write_atomically(out_path, document.patched(origins))


def corrected_urdf_bytes(
    source_path: str | Path, origins: Mapping[str, pinocchio.SE3], note: str | None = None
) -> bytes:
    """The bytes of ``source_path`` with the given joint origins and note (see :meth:`UrdfDocument.patched`)."""
    return UrdfDocument.read(source_path).patched(origins, note)


