"""A calibration checked on another session: the instrument (and the markers) placed again on that session's rows.

A calibration is judged on a session it has not seen: another day, the
laser tracker set up elsewhere, the markers taken off and put back. The
robot's geometry (and joint errors) must carry over; the outside world
does not. So before judging, each model's measurement-frame placement is
refitted on the new rows (``base``), and with ``tool`` its marker points
too: the same least-squares fit of base and markers that a calibration
starts from (:func:`pincal.fit.registration.register_base_and_tool`,
alternating exact steps), on the calibrated kinematics held fixed.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from pincal.errors import DataError
from pincal.fit.registration import points_given_base, register_base_and_tool
from pincal.transforms import kabsch
from pincal.use.calibrated import CalibratedRobot, ModelFit, frame_poses

#: What ``--register`` may refit.
PARTS = ("base", "tool")


def parse_parts(text: str, flag: str = "--register") -> tuple[str, ...]:
    """``base``, ``tool`` or ``base,tool`` as the parts to refit, in :data:`PARTS` order.

    Raises:
        DataError: Another word, or none.
    """
    words = [w.strip() for w in text.split(",")]
    if not words or any(w not in PARTS for w in words):
        raise DataError(f"{flag} takes base, tool or base,tool (what to refit on the data), not '{text}'")
    return tuple(p for p in PARTS if p in words)


def register_session(calibrated: CalibratedRobot, joint_positions: np.ndarray, points: np.ndarray,
                     parts: tuple[str, ...]) -> CalibratedRobot:
    """``calibrated`` with each model's base (``"base"``) and marker points (``"tool"``) refitted on these rows.

    Every model is refitted on its own kinematics: the calibrated one (with
    its joint correction), the nominal one and the geometry alone, so that
    each is judged as placed at its best on this session.

    Args:
        calibrated: The calibrated robot.
        joint_positions: (R, n) joint readings [rad] / [m].
        points: (R, K, 3) measured points in this session's measurement frame [m], NaN where not seen;
            with ``tool`` refitted, K need not be the calibration's (the markers were re-mounted).
        parts: What to refit (see :func:`parse_parts`).

    Raises:
        DataError: Too few measured points, or (tool not refitted) another number of markers.
    """
    if not parts:
        return calibrated
    if "tool" not in parts and points.shape[1] != len(calibrated.calibrated.tool_points):
        raise DataError(f"the validation data has {points.shape[1]} marker(s), the calibration "
                        f"{len(calibrated.calibrated.tool_points)} (--register base,tool refits re-mounted markers)")
    seen = np.all(np.isfinite(points), axis=2)
    if seen.sum() < 3:
        raise DataError("--register needs at least 3 measured points")
    robot = calibrated.robot
    whole = frame_poses(robot, calibrated.chain_model(), calibrated.model_angles(joint_positions))
    nominal = frame_poses(robot, robot.chain_model, joint_positions)
    alone = calibrated.geometry_alone
    out = replace(calibrated, calibrated=_refitted(whole, calibrated.calibrated, points, seen, parts),
                  nominal=_refitted(nominal, calibrated.nominal, points, seen, parts))
    if alone is not None:
        poses = frame_poses(robot, alone.chain_model(), joint_positions)
        out = replace(out, geometry_alone=replace(alone, calibrated=_refitted(poses, alone.calibrated, points, seen,
                                                                              parts), nominal=out.nominal))
    return out


def _refitted(tool_poses: np.ndarray, fit: ModelFit, points: np.ndarray, seen: np.ndarray,
              parts: tuple[str, ...]) -> ModelFit:
    """``fit`` with its base and/or marker points fitted to ``points`` at (R, 4, 4) tool poses in the root frame."""
    rotations, translations = tool_poses[:, :3, :3], tool_poses[:, :3, 3]
    if parts == ("base", "tool"):
        base, markers = register_base_and_tool(rotations, translations, points)
        return ModelFit(base, markers, None)
    if parts == ("tool",):
        return ModelFit(fit.base_placement, points_given_base(rotations, translations, points, seen,
                                                              fit.base_placement), None)
    in_root = np.einsum("rij,kj->rki", rotations, fit.tool_points) + translations[:, None]
    return replace(fit, base_placement=kabsch(in_root[seen], points[seen]))


__all__ = ["PARTS", "parse_parts", "register_session"]
