"""The model's overall scale: the direction that scales every length, and the model scaled.

Scaling the arm, the tool, the base translation and the planes together by
``1 + e`` changes no plane contact and no ratio of distances: where the data
hold only such measurements, the scale is a gauge (:mod:`pincal.fit.gauge`).
"""

from __future__ import annotations

import numpy as np

from pincal.model.parametrisation import Parametrisation
from pincal.transforms import se3


def scale_direction(param: Parametrisation, phi: np.ndarray) -> np.ndarray:
    """(P,) the step that scales every length of the model about the measurement frame origin.

    If the Jacobian maps it to nothing, the data cannot tell the overall scale
    (prismatic joint readings, or measured positions, fix it).
    """
    if param.sessions:
        return param.over_sessions(phi, lambda session, local: scale_direction(session.param, local))
    out = np.zeros(param.size)
    lengths = param.length_mask()
    out[lengths] = phi[lengths]
    base = param.base_placement(phi)
    out[param.base_slice.start : param.base_slice.start + 3] = (
        base.rotation.T @ base.translation + param.first_axis_frame.translation
    )
    tool_in_axis = param.links[-1].axis_frame.inverse() * param.robot.tool_in_last_joint
    lever = tool_in_axis.rotation.T @ tool_in_axis.translation
    for k in range(param.n_frames):
        placement = param.tool_placement(phi, k)
        start = param.frame_slice.start + 6 * k
        out[start : start + 3] = placement.rotation.T @ (placement.translation + lever)
    if param.n_markers:
        out[param.tool_slice] = (param.tool_points(phi) + lever).reshape(-1)
    out[param.plane_slice.start + 2 : param.plane_slice.stop : 3] = phi[param.plane_slice.start + 2 : param.plane_slice.stop : 3]
    out[param.point_slice] = phi[param.point_slice]
    return out


def scaled(param: Parametrisation, phi: np.ndarray, factor: float) -> np.ndarray:
    """The parameters of the same model scaled by ``factor`` about the measurement frame origin.

    Every length scales: joint lengths, the base translation (taken at the
    first joint's axis frame), marker points (taken at the last joint's
    axis frame) and plane offsets; angles do not. ``scale_direction`` is
    the derivative of this at ``factor = 1``.
    """
    if param.sessions:
        return param.over_sessions(phi, lambda session, local: scaled(session.param, local, factor))
    out = phi.copy()
    lengths = param.length_mask()
    out[lengths] = factor * phi[lengths]
    base = param.base_placement(phi)
    first = param.first_axis_frame.translation
    base_translation = factor * (base.translation + base.rotation @ first) - base.rotation @ first
    tool_in_axis = param.links[-1].axis_frame.inverse() * param.robot.tool_in_last_joint
    r, t = tool_in_axis.rotation, tool_in_axis.translation
    points = (factor * (phi[param.tool_slice].reshape(-1, 3) @ r.T + t) - t) @ r
    out = param.with_base_and_tool(out, se3(base.rotation, base_translation), points)
    for k in range(param.n_frames):
        x = param.tool_placement(phi, k)
        out = param.with_frame(out, se3(x.rotation, r.T @ (factor * (r @ x.translation + t) - t)), k)
    out[param.plane_slice.start + 2 : param.plane_slice.stop : 3] *= factor
    out[param.point_slice] *= factor
    return out
