"""Parameter and offset files (JSON or YAML, chosen by the file's extension).

The parameter file holds every estimated parameter with its unit, value,
standard deviation and nominal value, the base and tool estimates, the
joint errors (as the joint-correction file holds them), and the
identifiability report. The offset file is for controllers that take
encoder offsets themselves (``--offsets separate``): joint name -> offset,
with ``model angle = joint reading + offset``.

URDF's ``<calibration rising=... falling=...>`` is not used for offsets:
it describes reference switches for homing, and no URDF consumer (Pinocchio,
robot_state_publisher, MoveIt, ros2_control) adds it to joint readings.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

from pincal.io.documents import check_document_path, document_bytes
from pincal.io.files import write_atomically
from pincal.io.urdf_text import rotation_to_rpy
from pincal.report.geometry_alone import file_note, geometry_alone_section

if TYPE_CHECKING:  # annotations only: reading a document's format needs no fit
    from pincal.fit.result import CalibrationResult

__all__ = ["OFFSET_CONVENTION", "check_document_path", "document_bytes", "offsets_document", "parameters_document",
           "write_document"]

OFFSET_CONVENTION = "model angle = joint reading + offset [rad] ([m] for prismatic joints)"


def parameters_document(result: CalibrationResult) -> dict:
    """Everything estimated, with units and uncertainty."""
    from pincal import __version__

    ident = result.identifiability
    std = {row["name"]: row["std"] for row in result.parameter_table()}  # None: not identifiable
    base = result.base_placement
    document = {
        "pincal_version": __version__,
        "robot": result.param.robot.source,
        "tool_frame": result.param.robot.tool_frame,
        "measurement": result.param.tool_kind,
        "units": {"length": "m", "angle": "rad"},
        "base_placement": {
            "frame": "URDF root in the measurement frame",
            "xyz": base.translation.tolist(),
            "rpy": rotation_to_rpy(base.rotation).tolist(),
        },
        "encoder_offsets": {
            "convention": OFFSET_CONVENTION,
            "joints": {name: {"value": v, "std": std[f"{name}.offset"]} for name, v in result.offsets.items()},
        },
        "parameters": result.parameter_table(),
        "identifiability": {
            "identifiable_parameters": ident.n_identifiable,
            "condition_number": ident.condition_number,
            "not_identifiable": [{"name": u.name, "merges_with": list(u.merges_with)} for u in ident.unidentifiable],
        },
    }
    if result.joint_errors is not None:
        document["joint_errors"] = result.joint_errors.as_document()
        document["geometry"] = ("the whole model: these parameters, base and tool go with the joint errors; the "
                                "calibrated URDF holds geometry_alone")
        document["geometry_alone"] = geometry_alone_section(result)
    if result.identifiability.at_bound:
        document["identifiability"]["at_bound"] = list(result.identifiability.at_bound)
    if result.tool_placement is not None:
        tool = result.tool_placement
        document["tool_placement"] = {"frame": "measured frame in the tool frame", "xyz": tool.translation.tolist(),
                                      "rpy": rotation_to_rpy(tool.rotation).tolist()}
    else:
        document["tool_points"] = {"frame": "marker points in the tool frame", "points": result.tool_points.tolist()}
    return document


def offsets_document(result: CalibrationResult) -> dict:
    """Joint name -> encoder offset, for a controller: those of the geometry best used alone.

    A controller applies the offsets without the joint errors, to the URDF
    written beside them (``--offsets separate``): both hold
    :attr:`~pincal.fit.result.CalibrationResult.geometry_alone`.
    """
    alone = result.geometry_alone
    document = {"convention": OFFSET_CONVENTION, "joint_offsets": {k: float(v) for k, v in alone.offsets.items()}}
    note = file_note(result)
    if note is not None:
        document["geometry"] = note
    return document


def write_document(document: dict, path: str | os.PathLike) -> None:
    """Write ``document`` as YAML (``.yaml``/``.yml``) or JSON (``.json``), atomically."""
    write_atomically(path, document_bytes(document, path))
