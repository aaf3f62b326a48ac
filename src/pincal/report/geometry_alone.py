"""Which geometry each output holds, said in the output: the whole model, or the geometry best used alone.

With joint errors the calibration has two geometries. The whole model's
(the report's parameters, base and tool, and the ``model`` section that
``compensate`` and ``validate`` read) is exact only with its joint errors.
What a user loads alone (the URDF, a DH table, UR's kinematics file, a
controller's encoder offsets) holds the geometric calibration of the same
rows instead: the geometry that predicts best without them
(:attr:`~pincal.fit.result.CalibrationResult.geometry_alone`). The
joint-correction file carries the whole model's geometry with the
corrections, so that it is complete on its own.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pincal.io.urdf_text import rotation_to_rpy

if TYPE_CHECKING:  # annotations only: the parameter files' format is read before any fit
    from pincal.fit.result import CalibrationResult

#: The geometry best used alone, in one phrase.
ALONE = ("the geometric calibration of the same rows (fitted without joint errors): the geometry that predicts "
         "best when it is used alone")
#: The corrected URDF's comment when the calibration has joint errors.
URDF_NOTE = (
    "pincal: this URDF holds " + ALONE + ". The calibration's whole model adds joint errors that depend on the "
    "configuration ({models}), which no URDF can hold; they go with the whole model's own geometry, not with "
    "this one: the joint-correction file holds both, and pincal compensate and pincal validate read them from "
    "the report. Do not apply those corrections to this URDF."
)
#: The same for other files loaded alone (offsets, UR kinematics).
FILE_NOTE = "holds " + ALONE + "; the joint errors of the whole model ({models}) are not in it, nor to be applied to it"
#: What the joint-correction file's geometry is.
WHOLE_NOTE = ("the whole model's geometry: the joint corrections of this file apply to this geometry (its joint "
              "origins, encoder offsets folded in), not to the calibrated URDF, which holds " + ALONE)


def models_text(result: CalibrationResult) -> str:
    """The joint error models' names, for the notes."""
    return ", ".join(m.name for m in result.param.error_models)


def urdf_note(result: CalibrationResult) -> str | None:
    """The calibrated URDF's comment: none for a geometric calibration (its URDF is its whole model)."""
    return URDF_NOTE.format(models=models_text(result)) if result.param.has_joint_errors else None


def file_note(result: CalibrationResult) -> str | None:
    """What a file loaded alone holds, when that is not the whole model (None for a geometric calibration)."""
    return FILE_NOTE.format(models=models_text(result)) if result.param.has_joint_errors else None


def geometry_alone_section(result: CalibrationResult, selection=None, validation=None) -> dict:
    """The report's ``geometry_alone``: what the URDF, DH table, UR file and offsets hold, and how well it predicts.

    ``selection`` (auto) gives its held-out error from the table of
    candidates; ``validation`` (``--cv``, ``--holdout``) from the refits.
    """
    alone = result.geometry_alone
    section = {
        "same_as_whole_model": alone is result,
        "holds": ALONE if alone is not result else "the calibration is geometric: its geometry is the whole model",
        "used_by": ["--out (URDF)", "--offsets-file", "--ur-yaml", "pincal dh"],
        "rms_before": alone.rms_before,
        "rms_after": alone.rms_after,
        "base_placement": alone.base_placement.homogeneous.tolist(),
        "tool_points": alone.tool_points.tolist() if alone.param.n_markers else [],
        "encoder_offsets": alone.offsets,
        "parameters": [{k: row[k] for k in ("name", "unit", "value", "std")} for row in alone.parameter_table()
                       if row["nominal"] is not None],
    }
    if alone.tool_placement is not None:
        section["tool_placement"] = alone.tool_placement.homogeneous.tolist()
    if selection is not None:
        held = {s.name: s.rms_held_out for s in selection.scores}
        section["rms_held_out"] = held.get("geometric")
    if validation is not None and validation.errors_alone is not None:
        section["validation"] = {"folds": validation.folds, "rms_calibrated": validation.rms_alone}
    return section


def whole_model_geometry(result: CalibrationResult) -> dict:
    """The whole model's geometry for the joint-correction file: every chain joint's URDF origin, offsets, base and tool."""
    origins = result.joint_origins(fold_offsets=True, changed_only=False)
    base = result.base_placement
    section = {
        "holds": WHOLE_NOTE,
        "joint_origins": {name: {"xyz": o.translation.tolist(), "rpy": rotation_to_rpy(o.rotation).tolist()}
                          for name, o in origins.items()},
        "encoder_offsets": result.offsets,
        "base_placement": {"frame": "URDF root in the measurement frame", "xyz": base.translation.tolist(),
                           "rpy": rotation_to_rpy(base.rotation).tolist()},
    }
    if result.tool_placement is not None:
        tool = result.tool_placement
        section["tool_placement"] = {"frame": "measured frame in the tool frame", "xyz": tool.translation.tolist(),
                                     "rpy": rotation_to_rpy(tool.rotation).tolist()}
    else:
        section["tool_points"] = result.tool_points.tolist()
    return section


__all__ = ["ALONE", "file_note", "geometry_alone_section", "urdf_note", "whole_model_geometry"]
