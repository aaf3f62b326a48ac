"""The calibration report as JSON (the keys of the command-line contract, and more)."""

from __future__ import annotations

import json

import numpy as np

from pincal.result import CalibrationResult


def report_dict(result: CalibrationResult, inputs: dict[str, str] | None = None) -> dict:
    """Everything a user or a check needs from a calibration, JSON-ready.

    Units: metres and radians. ``base_placement`` is the URDF root in the
    measurement frame; a measured point is predicted as
    ``base_placement * FK_calibrated(q) * tool_point``.
    """
    from pincal import __version__

    norms_before = np.linalg.norm(result.errors_before, axis=-1)
    norms_after = np.linalg.norm(result.errors_after, axis=-1)
    measurements = result.problem.measurements[0]
    ident = result.identifiability
    return {
        "pincal_version": __version__,
        "inputs": dict(inputs or {}),
        "robot": result.param.robot.source,
        "tool_frame": result.param.robot.tool_frame,
        "chain": list(result.param.robot.joint_names),
        "rows": measurements.n_rows,
        "markers": measurements.n_markers,
        "base_placement": result.base_placement.homogeneous.tolist(),
        "tool_points": result.tool_points.tolist(),
        "rms_before": result.rms_before,
        "rms_after": result.rms_after,
        "max_before": float(np.nanmax(norms_before)),
        "max_after": float(np.nanmax(norms_after)),
        "identifiable_parameters": ident.n_identifiable,
        "condition_number": ident.condition_number,
        "noise_estimate": result.noise * measurements.sigma,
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
            }
            for s in result.stages
        ],
        "encoder_offsets": result.offsets,
        "parameters": result.parameter_table(),
        "not_identifiable": [{"name": u.name, "merges_with": list(u.merges_with)} for u in ident.unidentifiable],
    }


def report_json(result: CalibrationResult, inputs: dict[str, str] | None = None) -> str:
    """:func:`report_dict` as indented JSON text (deterministic key order)."""
    return json.dumps(report_dict(result, inputs), indent=2) + "\n"
