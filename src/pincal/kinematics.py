"""Chain kinematics at many configurations, and the analytic point Jacobian.

Pinocchio computes, per configuration, the joint placements and the joint
Jacobian (the encoder-offset columns). The columns of the geometric
parameters (theta, d, a, alpha, beta) are then assembled per joint from the
joint axis frames, vectorised over all rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pincal.parametrisation import Parametrisation
from pincal.transforms import apply


@dataclass(frozen=True)
class ChainState:
    """Kinematics of the chain at N configurations, in the URDF root frame.

    Attributes:
        rotations: (N, n, 3, 3) rotation of each chain joint frame.
        translations: (N, n, 3) origin of each chain joint frame [m].
        joint_jacobian: (N, 6, n) joint Jacobian in Pinocchio's WORLD
            convention (linear rows: velocity of the point at the root origin),
            or None when not requested.
    """

    rotations: np.ndarray
    translations: np.ndarray
    joint_jacobian: np.ndarray | None


def chain_state(model: pin.Model, configurations: np.ndarray, jacobian: bool = True) -> ChainState:
    """Joint frames (and joint Jacobians) of every chain joint at each configuration.

    Args:
        model: The chain model (joint ``k + 1`` is chain joint ``k``; nv = n).
        configurations: (N, nq) Pinocchio configurations.
        jacobian: Also compute the joint Jacobians.
    """
    data = model.createData()
    n_rows, n = configurations.shape[0], model.njoints - 1
    homogeneous = np.empty((n_rows, n, 4, 4))
    jac = np.empty((n_rows, 6, model.nv)) if jacobian else None
    for i, q in enumerate(configurations):
        if jacobian:
            pin.computeJointJacobians(model, data, q)
            jac[i] = data.J
        else:
            pin.forwardKinematics(model, data, q)
        for k in range(n):
            homogeneous[i, k] = data.oMi[k + 1].homogeneous
    return ChainState(homogeneous[..., :3, :3], homogeneous[..., :3, 3], jac)


def tool_points_in_root(param: Parametrisation, state: ChainState, points: np.ndarray) -> np.ndarray:
    """Marker points in the URDF root frame.

    Args:
        param: The parametrisation (gives the tool frame in the last joint).
        state: Chain kinematics at N configurations.
        points: (K, 3) marker points in the tool frame [m].

    Returns:
        (N, K, 3) points in the root frame [m].
    """
    tool = param.robot.tool_in_last_joint
    in_last_joint = apply(tool.rotation, tool.translation, points)  # (K, 3)
    r, t = state.rotations[:, -1], state.translations[:, -1]
    return np.einsum("nij,kj->nki", r, in_last_joint) + t[:, None, :]


def joint_columns(param: Parametrisation, phi: np.ndarray, state: ChainState, points: np.ndarray) -> np.ndarray:
    """d(point in root frame) / d(joint parameters), analytic.

    Args:
        param: The parametrisation.
        phi: Current parameter vector (the state must be computed with it).
        state: Chain kinematics with joint Jacobians.
        points: (N, K, 3) marker points in the root frame [m].

    Returns:
        (N, K, 3, P) with non-zero columns for the joint blocks only.
    """
    out = np.zeros(points.shape + (param.size,))
    jac = state.joint_jacobian
    for k, (link, block) in enumerate(zip(param.links, param.joint_slices)):
        columns = _link_columns(link, phi[block], state, k, points)
        linear, angular = jac[:, None, :3, k], jac[:, None, 3:, k]
        if link.joint.prismatic:
            columns["offset"] = np.broadcast_to(linear, points.shape)
        else:
            columns["offset"] = linear + np.cross(angular, points)
        for kind, i in zip(link.kinds, range(block.start, block.stop)):
            out[..., i] = columns[kind]
    return out


@dataclass(frozen=True)
class _LinkFrames:
    """World directions and points of one joint's link transform at N rows (see parametrisation)."""

    z0: np.ndarray  # (N, 3) previous joint axis
    x1: np.ndarray  # (N, 3) common normal (after theta)
    y2: np.ndarray  # (N, 3) Hayati beta axis (after theta, alpha)
    o0: np.ndarray  # (N, 3) previous axis frame origin
    ok: np.ndarray  # (N, 3) this axis frame origin


def _link_frames(link, values, state: ChainState, k: int) -> _LinkFrames:
    p = dict(zip(link.kinds, values))
    prev = link.previous_axis_frame
    r0 = state.rotations[:, k - 1] @ prev.rotation
    theta, alpha = p.get("theta", 0.0), p.get("alpha", 0.0)
    y_tilted = np.array([-np.sin(theta) * np.cos(alpha), np.cos(theta) * np.cos(alpha), np.sin(alpha)])
    x1 = np.array([np.cos(theta), np.sin(theta), 0.0])
    o0 = apply(state.rotations[:, k - 1], state.translations[:, k - 1], prev.translation)
    # The axis frame origin from the link transform itself, not from joint k's frame,
    # which a prismatic joint k has already slid along its axis.
    step = p["a"] * x1 + p.get("d", 0.0) * np.array([0.0, 0.0, 1.0])
    return _LinkFrames(z0=r0[:, :, 2], x1=r0 @ x1, y2=r0 @ y_tilted, o0=o0, ok=o0 + r0 @ step)


def _link_columns(link, values, state: ChainState, k: int, points: np.ndarray) -> dict[str, np.ndarray]:
    """Linear columns of one joint's placement parameters (relative to the previous axis)."""
    if link.form == "root":
        return {}
    f = _link_frames(link, values, state, k)
    lever = points - f.ok[:, None, :]
    x1 = f.x1[:, None, :]
    columns = {"a": np.broadcast_to(x1, points.shape), "alpha": np.cross(x1, lever)}
    if "theta" in link.kinds:
        columns["theta"] = np.cross(f.z0[:, None, :], points - f.o0[:, None, :])
    if link.form == "dh":
        columns["d"] = np.broadcast_to(f.z0[:, None, :], points.shape)
    else:
        columns["beta"] = np.cross(f.y2[:, None, :], lever)
    return columns


def joint_angular_columns(param: Parametrisation, phi: np.ndarray, state: ChainState) -> np.ndarray:
    """Angular velocity of the tool (root frame) per unit change of each joint parameter.

    Returns:
        (N, 3, P), non-zero for the joint blocks' rotational parameters.
    """
    out = np.zeros((state.rotations.shape[0], 3, param.size))
    for k, (link, block) in enumerate(zip(param.links, param.joint_slices)):
        index = dict(zip(link.kinds, range(block.start, block.stop)))
        if not link.joint.prismatic:
            out[:, :, index["offset"]] = state.joint_jacobian[:, 3:, k]
        if link.form == "root":
            continue
        f = _link_frames(link, phi[block], state, k)
        out[:, :, index["alpha"]] = f.x1
        if "theta" in index:
            out[:, :, index["theta"]] = f.z0
        if "beta" in index:
            out[:, :, index["beta"]] = f.y2
    return out
