"""UR's DH chain with a controller's calibration.conf deltas, as exact ur_description segments."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pinocchio as pin

from pincal.errors import DataError, RobotError
from pincal.transforms import rot_x, rot_z, se3
from pincal.ur.model import DH_DELTAS, SEGMENTS, UR_DH, UR_DH_ALPHA, UR_MODELS, URKinematics

def ur_dh_kinematics(model: str, deltas: Mapping[str, np.ndarray] | None = None) -> URKinematics:
    """The exact ur_description segments of UR's DH chain with calibration.conf deltas.

    The chain is ``T_i = Rz(theta_i + dtheta_i) Tz(d_i + dd_i) Tx(a_i + da_i)
    Rx(alpha_i + dalpha_i)`` from UR's Base frame (base_link_inertia) to the
    flange (DH frame 6 = wrist_3_link = tool0), with UR's nominal DH of ``model``.

    Joint ``i``'s URDF frame sits on joint ``i``'s axis, turned by ``dtheta_i``;
    each is then slid along its own axis, and a link frame spun about it
    (moves that commute with the joint rotation, so the chain is unchanged),
    so that every segment lands near its nominal value: the shoulder and
    wrist_3 joints keep their full ``d``, a joint after a parallel axis lies
    at its nominal height along that axis, other joints at the point of their
    axis nearest the nominal one, and the upper arm and forearm link frames
    are spun to point along their arm. Calibrations whose parallel axes put
    ``d`` hundreds of metres out thus give ordinary segments. Non-zero
    ``a_6``/``alpha_6`` give a ``flange`` segment (see :data:`FLANGE_JOINT`).

    Args:
        model: One of :data:`UR_MODELS`.
        deltas: ``delta_theta``, ``delta_a``, ``delta_d``, ``delta_alpha`` (six
            values each, as from :func:`read_calibration_conf`); a missing key is zeros.
    """
    theta, d, a, alpha = _calibrated_dh(model, deltas or {})
    segments, pending = [], pin.SE3.Identity()  # pending: DH frame i-1 in link frame i-1
    for k in range(6):
        axis = pending * se3(rot_z(theta[k]))
        slide = d[k] if k in (0, 5) else _slide(axis, _nominal_translation(model, k))
        segments.append(axis * se3(translation=(0.0, 0.0, slide)))
        pending = se3(translation=(0.0, 0.0, d[k] - slide)) * se3(translation=(a[k], 0.0, 0.0)) * se3(rot_x(alpha[k]))
    spins = [0.0] * 6
    for k in (2, 3):  # the segments after a parallel axis: spin their parent link along the arm
        spins[k - 1] = _spin(segments[k].translation, _nominal_translation(model, k))
    result = {
        name: se3(rot_z(-spins[k - 1] if k else 0.0)) * segments[k] * se3(rot_z(spins[k]))
        for k, name in enumerate(SEGMENTS)
    }
    if not pending.isIdentity(1e-12):  # a6 or alpha6 beyond rounding
        result["flange"] = pending
    return URKinematics(result)


def _calibrated_dh(model: str, deltas: Mapping[str, np.ndarray]) -> tuple[np.ndarray, ...]:
    if model not in UR_DH:
        raise RobotError(f"unknown UR model '{model}' (known: {', '.join(UR_MODELS)})")
    values = {}
    for key in DH_DELTAS:
        values[key] = np.asarray(deltas.get(key, np.zeros(6)), dtype=float).reshape(-1)
        if values[key].size != 6 or not np.all(np.isfinite(values[key])):
            raise DataError(f"{key} must hold six finite numbers, got {values[key].tolist()}")
    d, a = (np.array(v) for v in UR_DH[model])
    return (
        values["delta_theta"],
        d + values["delta_d"],
        a + values["delta_a"],
        np.array(UR_DH_ALPHA) + values["delta_alpha"],
    )


def _nominal_translation(model: str, k: int) -> np.ndarray:
    """Segment k's nominal translation, Tx(a_{k-1}) Rx(alpha_{k-1}) Tz(d_k), in its parent link frame [m]."""
    d, a = UR_DH[model]
    alpha = UR_DH_ALPHA[k - 1]
    return np.array([a[k - 1], -math.sin(alpha) * d[k], math.cos(alpha) * d[k]])


def _slide(axis: pin.SE3, target: np.ndarray) -> float:
    """How far along its z axis to move ``axis`` (a frame on the joint axis) to approach ``target``.

    An axis roughly parallel to the parent's z keeps the target's height along
    the parent axis; any other takes the point nearest the target.
    """
    direction, origin = axis.rotation[:, 2], axis.translation
    if abs(direction[2]) >= 0.5:
        return float((target[2] - origin[2]) / direction[2])
    return float(direction @ (target - origin))


def _spin(translation: np.ndarray, target: np.ndarray) -> float:
    """The turn about z that brings ``translation``'s xy part onto ``target``'s direction [rad]."""
    if math.hypot(*translation[:2]) < 1e-9 or math.hypot(*target[:2]) < 1e-9:
        return 0.0
    angle = math.atan2(translation[1], translation[0]) - math.atan2(target[1], target[0])
    return math.remainder(angle, 2.0 * math.pi)


__all__ = ["ur_dh_kinematics"]
