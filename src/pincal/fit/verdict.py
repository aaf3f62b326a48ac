"""Whether a calibration may be used: what would make its result wrong or worse than the nominal model.

A fit always lowers the residuals it was fitted to; that alone proves
nothing. A result is refused when the evidence says it is worse than not
calibrating: held-out rows predicted worse than by the nominal model, a
model whose own uncertainty exceeds the nominal model's whole error, or a
result that shows the data cannot belong to this robot as described
(millimetres read as metres, a wrong tool frame, another robot's data):
errors left far above any instrument's noise, or joint parameters moved
many tolerances from nominal.
"""

from __future__ import annotations

import numpy as np

from pincal.fit.prior import DEFAULT_PRIOR, Prior
from pincal.fit.result import CalibrationResult

#: A joint parameter this many reference tolerances from nominal means the data do not fit the robot.
TOLERANCES_MOVED = 10.0
#: Calibrated position errors above this RMS [m] are no instrument's noise: the data do not fit the robot.
MISFIT = 10e-3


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
    if result.rms_after_inliers > MISFIT:  # with a robust loss, the rows it did not down-weight
        out.append(
            f"the calibrated model still misses the measurements by {result.rms_after_inliers * 1e3:.4g} mm RMS (more than "
            f"{MISFIT * 1e3:g} mm): the data do not fit this robot as described (robot, tool frame, units, or "
            "readings out of step with the measurements?)"
        )
    moved = _largest_move(result, reference)
    if moved is not None:
        out.append(moved)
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
