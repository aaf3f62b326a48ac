"""The calibration report as JSON (the keys of the command-line contract, and more)."""

from __future__ import annotations

import numpy as np

from pincal.use.calibration_file import calibration_document
from pincal.report.campaign_sections import (
    GAUGE_NOTE, gauge_names, outliers_section, points_section, sessions_section, tool_placement_entry,
)
from pincal.io.strict_json import strict_json
from pincal.report.geometry_alone import geometry_alone_section
from pincal.report.summary import warnings_for
from pincal.fit.result import CalibrationResult
from pincal.fit.uncertainty import uncertainty


def report_dict(
    result: CalibrationResult, inputs: dict[str, str] | None = None, validation=None, row_lines=None, parts=None,
    selection=None, weighting=None,
) -> dict:
    """Everything a user or a check needs from a calibration, JSON-ready.

    Units: metres and radians. ``base_placement`` is the URDF root in the
    measurement frame (the first session's, with several); a measured point
    is predicted as ``base_placement * FK_calibrated(q) * tool_point`` (with
    the joint errors applied to the readings, if any: ``joint_errors``).
    ``row_lines`` maps the first model's rows to the file lines they came
    from, ``parts`` (:class:`~pincal.measurements.from_table.TablePart`, one
    per model) every model's rows to their file and line (for naming outliers).
    ``selection`` is the :class:`~pincal.fit.model_selection.ModelSelection` that chose the model, if any;
    ``weighting`` the :class:`~pincal.fit.pose_weighting.WeightingChoice` of pose rows' orientation weight.
    """
    from pincal import __version__

    norms_before = np.linalg.norm(result.errors_before, axis=-1)
    norms_after = np.linalg.norm(result.errors_after, axis=-1)
    ident = result.identifiability
    gauge = gauge_names(result)
    models = result.problem.measurements
    tool = result.tool_placement
    report = {
        "pincal_version": __version__,
        "inputs": dict(inputs or {}),
        "robot": result.param.robot.source,
        "tool_frame": result.param.robot.tool_frame,
        "chain": list(result.param.robot.joint_names),
        "rows": result.n_rows,
        "measurement": result.param.tool_kind,
        "markers": result.param.n_markers,
        "base_placement": result.base_placement.homogeneous.tolist(),
        "tool_points": result.tool_points.tolist() if result.param.n_markers else [],
        **({"tool_placement": tool_placement_entry(result)} if tool is not None else {}),
        "rms_before": result.rms_before,
        "rms_after": result.rms_after,
        "max_before": float(np.nanmax(norms_before)),
        "max_after": float(np.nanmax(norms_after)),
        "identifiable_parameters": ident.n_identifiable,
        "condition_number": ident.condition_number,
        "noise_scale": result.noise,
        "noise_estimate": result.noise * models[0].sigma,
        "noise_source": {"estimate": "estimated from the residuals", "stated": "stated (--noise)",
                         "known": "stated and taken as known (--noise-known)"}[result.noise_mode],
        "converged": result.converged,
        "iterations": result.iterations,
        "stages": [
            {
                "name": s.name,
                "free_parameters": int(s.free.sum()),
                "iterations": s.solver.iterations,
                "cost": s.solver.cost,
                "converged": s.solver.converged,
                "message": s.solver.message,
                "costs": list(s.solver.costs),
            }
            for s in result.stages
        ],
        "encoder_offsets": result.offsets,
        "parameters": result.parameter_table(),
        "not_identifiable": [{"name": u.name, "merges_with": list(u.merges_with), "gauge": u.name in gauge}
                             for u in ident.unidentifiable],
        "weak_parameters": [
            {"name": w.name, "reason": w.reason, "data_over_tolerance": w.ratio,
             "handling": "held at nominal" if result.problem.prior is None else "left to the prior"}
            for w in ident.weak
        ],
    }
    if gauge:
        report["gauge"] = gauge
        report["gauge_note"] = GAUGE_NOTE
    if result.param.sessions:
        report["sessions"] = sessions_section(result)
    if result.param.points:
        report["points"] = points_section(result)
    report["uncertainty"] = uncertainty(result).as_dict()
    report["warnings"] = warnings_for(result)
    from pincal.report.observations import observations_section

    from pincal.report.cameras import cameras_section

    observations = observations_section(result)
    if observations:
        report["observations"] = observations
    cameras = cameras_section(result)
    if cameras:
        report["cameras"] = cameras
    report["scale_identifiable"] = result.scale_observable
    if not result.scale_observable:
        report["scale_note"] = (
            "the measurements do not fix the overall scale (plane contacts, fixed points or bearings alone, without "
            "a known distance or scale bar): lengths keep the nominal model's scale (norm of the joint lengths), an assumption, not a "
            "finding"
        )
    if result.param.planes:
        report["planes"] = [
            {"name": name, "normal": result.param.plane(result.phi, k)[0].tolist(), "offset": result.param.plane(result.phi, k)[1]}
            for k, name in enumerate(result.param.planes)
        ]
    if result.robust_threshold is not None:
        report["robust_threshold"] = result.robust_threshold
        report["rms_after_inliers"] = result.rms_after_inliers
        report["outliers"] = outliers_section(result, parts, row_lines)
    prior = result.problem.prior
    report["prior"] = None if prior is None else {"length": prior.length, "angle": prior.angle, "offset": prior.offset,
                                                  "harmonic": prior.harmonic, "deflection": prior.deflection}
    report["joint_error_model"] = [m.name for m in result.param.error_models] or "geometric"
    report["joint_errors"] = None if result.joint_errors is None else result.joint_errors.as_document()
    if ident.at_bound:
        report["at_bound"] = [{"name": name, "bound": 0.0, "reason": "a negative compliance is not physical: held at 0"}
                              for name in ident.at_bound]
    if selection is not None:
        report["model_selection"] = selection.as_dict()
    if weighting is not None:
        report["pose_weighting"] = weighting.as_dict()
    if validation is not None:
        report["validation"] = validation.as_dict()
    report["geometry_alone"] = geometry_alone_section(result, selection, validation)
    if tool is not None:
        report["orientation_rms_before"] = result.orientation_rms(result.stages[0].solver.phi)
        report["orientation_rms_after"] = result.orientation_rms()
    report["model"] = calibration_document(result.calibrated_robot())
    return report


def report_json(result: CalibrationResult, inputs: dict[str, str] | None = None, validation=None) -> str:
    """:func:`report_dict` as indented, strict JSON text (deterministic key order; no NaN or Infinity)."""
    return strict_json(report_dict(result, inputs, validation))
