"""Whether a calibration may be used: what would make its result wrong or worse than the nominal model.

A fit always lowers the residuals it was fitted to; that alone proves
nothing. A result is refused when the evidence says it is worse than not
calibrating: held-out rows predicted worse than by the nominal model, a
model whose own uncertainty exceeds the nominal model's whole error, or a
result that shows the data cannot belong to this robot as described
(millimetres read as metres, a wrong tool frame, another robot's data):
joint parameters moved many tolerances from nominal, or a calibration that
explains little of the nominal model's error and leaves residuals no
instrument's noise could be.

No threshold is an absolute length: a 12 mm residual is ordinary for a
large or elastic robot under motion capture (an elastic humanoid arm went
from 23 to 12 mm) and damning for a laser tracker on a small arm. The misfit
test is relative twice over: to the nominal model's error (the calibration
removed little of it) and to the extent of the measured workspace (the
residual is a sizeable fraction of how far the tool moved, where any
instrument measures to a fraction of a percent of its range).
"""

from __future__ import annotations

import numpy as np

from pincal.fit.prior import DEFAULT_PRIOR, Prior
from pincal.fit.result import CalibrationResult, predict_points

#: A joint parameter this many reference tolerances from nominal means the data do not fit the robot.
TOLERANCES_MOVED = 10.0
#: A calibration whose RMS error stays above this fraction of the nominal model's explained little.
LITTLE_GAIN = 0.8
#: Residuals above this fraction of the RMS extent of the tool's positions are no instrument's noise
#: (trackers measure to 1e-5 of their range, motion capture and cameras to about 1e-3).
IMPLAUSIBLE_NOISE = 0.03


def refusals(
    result: CalibrationResult, predicted_rms: float, validation=None, reference: Prior = DEFAULT_PRIOR
) -> list[str]:
    """Why ``result`` should not be used, each reason one sentence with its evidence (empty: usable).

    Args:
        result: The calibration.
        predicted_rms: Its predicted accuracy [m] (see :mod:`pincal.fit.uncertainty`).
        validation: Held-out errors, if computed (:mod:`pincal.fit.validation`).
        reference: Tolerances that judge how far parameters moved (the default prior's).
    """
    out = []
    if validation is not None and validation.rms_calibrated > validation.rms_nominal:
        out.append(
            f"the calibrated model predicts the held-out rows worse than the nominal model "
            f"({validation.rms_calibrated * 1e3:.4g} against {validation.rms_nominal * 1e3:.4g} mm RMS)"
        )
    if predicted_rms > result.rms_before:
        out.append(
            f"the calibrated model's own uncertainty ({predicted_rms * 1e3:.4g} mm RMS) exceeds the nominal model's "
            f"error ({result.rms_before * 1e3:.4g} mm RMS): measure more, and more varied, configurations"
        )
    misfit = _misfit(result)
    if misfit is not None:
        out.append(misfit)
    moved = _largest_move(result, reference)
    if moved is not None:
        out.append(moved)
    return out + _alone_refusals(result, validation, reference)


def _alone_refusals(result: CalibrationResult, validation, reference: Prior) -> list[str]:
    """Why the geometry written alone (the URDF of a calibration with joint errors) should not be used."""
    alone = result.geometry_alone
    if alone is result:
        return []
    out = []
    if validation is not None and validation.errors_alone is not None and validation.rms_alone > validation.rms_nominal:
        out.append(f"the calibrated URDF (the geometry alone, without the joint errors) predicts the held-out rows "
                   f"worse than the nominal model ({validation.rms_alone * 1e3:.4g} against "
                   f"{validation.rms_nominal * 1e3:.4g} mm RMS)")
    moved = _largest_move(alone, reference)
    if moved is not None:
        out.append(f"in the calibrated URDF (the geometry alone): {moved}")
    return out


def _largest_move(result: CalibrationResult, reference: Prior) -> str | None:
    """The joint parameter moved furthest from nominal, if beyond :data:`TOLERANCES_MOVED` tolerances."""
    sigmas = reference.sigmas(result.param)
    # Geometry only: a large joint error weight is an effect the data show, not a sign of wrong units.
    joint = np.isfinite(sigmas) & np.array([p.block == "joint" for p in result.param.parameters])
    if not joint.any():
        return None
    moved = np.where(joint, np.abs(result.phi - result.param.nominal) / np.where(joint, sigmas, 1.0), 0.0)
    i = int(np.argmax(moved))
    if moved[i] <= TOLERANCES_MOVED:
        return None
    p = result.param.parameters[i]
    change = result.phi[i] - result.param.nominal[i]
    moved_by = f"{p.name} moved {change:.4g} {p.unit} from nominal ({moved[i]:.3g} times its tolerance {sigmas[i]:g} {p.unit})"
    if p.name in {w.name for w in result.identifiability.weak}:
        why = "the data cannot pin it down"
        if result.noise_mode != "estimate" and result.noise > 3.0:
            stated = result.problem.measurements[0].sigma
            why += (f", and the stated noise ({stated:g} m) is {result.noise:.3g} times below the residuals: "
                    "leave --noise out to estimate it")
        return f"{moved_by}: {why}"
    return f"{moved_by}: the data do not fit this robot (units, tool frame, or another robot's data?)"


def workspace_extent(result: CalibrationResult) -> float:
    """RMS distance [m] of the calibrated model's tool points over the data's readings from their centre."""
    readings = np.concatenate([getattr(m, "model", m).joint_positions for m in result.problem.measurements])
    points = predict_points(result.param, result.phi, readings).reshape(-1, 3)
    return float(np.sqrt(np.mean(np.sum((points - points.mean(axis=0)) ** 2, axis=1))))


def _misfit(result: CalibrationResult) -> str | None:
    """The reason, if the calibration explains little of the nominal error and leaves residuals no noise can be."""
    after = result.rms_after_inliers  # with a robust loss, the rows it did not down-weight
    if not after > LITTLE_GAIN * result.rms_before:
        return None
    extent = workspace_extent(result)
    if not after > IMPLAUSIBLE_NOISE * extent:
        return None
    return (f"the calibrated model still misses the measurements by {after * 1e3:.4g} mm RMS, "
            f"{after / result.rms_before:.0%} of the nominal model's {result.rms_before * 1e3:.4g} mm "
            f"and {after / extent:.1%} of the {extent * 1e3:.4g} mm RMS extent the tool moved over: no "
            "instrument's noise, so the data do not fit this robot as described (robot, tool frame, units, or "
            "readings out of step with the measurements?)")
