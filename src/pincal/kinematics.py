"""Chain kinematics at many configurations, and the analytic point Jacobian.

The chain's joint frames and joint Jacobian (the encoder-offset columns)
come from the chain product over Pinocchio's joint placements, evaluated
for all rows at once. The columns of the geometric parameters (theta, d, a,
alpha, beta) are then assembled per joint from the joint axis frames,
vectorised over all rows.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pincal.parametrisation import Parametrisation
from pincal.transforms import apply


@dataclass(frozen=True)
class ChainState:
    """Kinematics of the chain at N configurations, in the URDF root frame (or the base given).

    Attributes:
        rotations: (N, n, 3, 3) rotation of each chain joint frame.
        translations: (N, n, 3) origin of each chain joint frame [m].
        axes: (N, n, 3) each joint's axis direction, or None when not requested.
        prismatic: (n,) True for prismatic joints.
    """

    rotations: np.ndarray
    translations: np.ndarray
    axes: np.ndarray | None
    prismatic: np.ndarray

    @property
    def joint_jacobian(self) -> np.ndarray:
        """(N, 6, n) joint Jacobian in Pinocchio's WORLD convention (linear rows: velocity of
        the point at the origin, ``o_k x z_k`` for a revolute joint; angular rows: ``z_k``)."""
        p = self.prismatic[None, :, None]
        linear = np.where(p, self.axes, cross(self.translations, self.axes))
        return np.concatenate([linear, np.where(p, 0.0, self.axes)], axis=2).transpose(0, 2, 1)


def chain_state(
    robot,
    placements: Sequence[pin.SE3],
    joint_positions: np.ndarray,
    jacobian: bool = True,
    base: pin.SE3 | None = None,
) -> ChainState:
    """Joint frames (and joint Jacobians) of every chain joint at each configuration, all rows at once.

    The chain product ``T_k = T_{k-1} M_k R_k(q_k)`` is evaluated in numpy
    over all rows together (Pinocchio offers no batched kinematics from
    Python, and one call per row costs more than the whole batch): the
    placements ``M_k`` are Pinocchio's, and the tests hold the result to
    Pinocchio's forward kinematics to 1e-12.

    Args:
        robot: The robot (its chain joints' axes and types).
        placements: Joint placements of the chain (parent joint -> joint), e.g.
            ``Parametrisation.joint_placements(phi)``.
        joint_positions: (N, n) joint readings [rad] / [m].
        jacobian: Also compute the joint Jacobians.
        base: Express everything in this frame instead of the URDF root
            (the URDF root's placement in it, e.g. the measurement frame).
    """
    q = np.atleast_2d(np.asarray(joint_positions, dtype=float))
    n_rows, n = q.shape[0], len(robot.chain)
    rotations = np.empty((n_rows, n, 3, 3))
    translations = np.empty((n_rows, n, 3))
    start = pin.SE3.Identity() if base is None else base
    r = np.broadcast_to(start.rotation, (n_rows, 3, 3))
    t = np.broadcast_to(start.translation, (n_rows, 3))
    axes = np.empty((n_rows, n, 3)) if jacobian else None
    for k, (joint, placement) in enumerate(zip(robot.chain, placements)):
        t = t + stack_times(r, placement.translation)
        r = stack_times(r, placement.rotation)
        axis = stack_times(r, joint.axis) if joint.prismatic or jacobian else None  # the joint turns about it
        if joint.prismatic:
            t = t + axis * q[:, k : k + 1]
        else:
            r = _rotated(r, joint.axis, q[:, k])
        rotations[:, k], translations[:, k] = r, t
        if jacobian:
            axes[:, k] = axis
    return ChainState(rotations, translations, axes, np.array([j.prismatic for j in robot.chain]))


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` over the last axis with broadcasting (numpy's cross costs more than the product here)."""
    a, b = np.broadcast_arrays(a, b)
    out = np.empty(a.shape)
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def stack_times(stack: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """``stack[i] @ matrix`` for (N, 3, 3) stacks and one (3, 3) matrix or (3,) vector, as one product."""
    rows = stack.reshape(-1, 3) @ matrix
    return rows.reshape(stack.shape[0], 3, *matrix.shape[1:]) if matrix.ndim == 2 else rows.reshape(-1, 3)


def _rotated(stack: np.ndarray, axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """``stack[i] @ Rot(axis, angles[i])``: two columns turned for a coordinate axis, Rodrigues otherwise."""
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    main = int(np.argmax(np.abs(axis)))
    if abs(axis[main]) == 1.0 and np.count_nonzero(axis) == 1:
        i, j = (main + 1) % 3, (main + 2) % 3
        s = s * axis[main]  # a negative axis turns the other way
        out = stack.copy()
        out[:, :, i] = c * stack[:, :, i] + s * stack[:, :, j]
        out[:, :, j] = c * stack[:, :, j] - s * stack[:, :, i]
        return out
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    rk = stack_times(stack, k)
    return stack + s[:, :, None] * rk + (1.0 - c)[:, :, None] * stack_times(rk, k)


def tool_points_in_frame(param: Parametrisation, state: ChainState, points: np.ndarray) -> np.ndarray:
    """Marker points in the frame the chain state is expressed in (the root, or the measurement frame).

    Args:
        param: The parametrisation (gives the tool frame in the last joint).
        state: Chain kinematics at N configurations.
        points: (K, 3) marker points in the tool frame [m].

    Returns:
        (N, K, 3) points [m].
    """
    tool = param.robot.tool_in_last_joint
    in_last_joint = apply(tool.rotation, tool.translation, points)  # (K, 3)
    r, t = state.rotations[:, -1], state.translations[:, -1]
    return (r.reshape(-1, 3) @ in_last_joint.T).reshape(r.shape[0], 3, -1).transpose(0, 2, 1) + t[:, None, :]


def joint_columns(param: Parametrisation, phi: np.ndarray, state: ChainState, points: np.ndarray) -> np.ndarray:
    """d(point in root frame) / d(joint parameters), analytic.

    Args:
        param: The parametrisation.
        phi: Current parameter vector (the state must be computed with it).
        state: Chain kinematics with joint axes.
        points: (N, K, 3) marker points in the root frame [m].

    Returns:
        (N, K, 3, P) with non-zero columns for the joint blocks only.
    """
    out = np.zeros(points.shape + (param.size,))
    for k, (link, block) in enumerate(zip(param.links, param.joint_slices)):
        columns = _link_columns(link, phi[block], state, k, points)
        axis = state.axes[:, None, k]
        if link.joint.prismatic:
            columns["offset"] = np.broadcast_to(axis, points.shape)
        else:
            columns["offset"] = cross(axis, points - state.translations[:, None, k])
        for kind, i in zip(link.kinds, range(block.start, block.stop)):
            out[..., i] = columns[kind]
    return out


@dataclass(frozen=True)
class _LinkFrames:
    """World directions and points of one joint's link transform at N rows (see parametrisation)."""

    z0: np.ndarray  # (N, 3) previous joint axis
    x1: np.ndarray  # (N, 3) common normal (after theta)
    y1: np.ndarray  # (N, 3) its normal in the plane (coaxial form's b)
    y2: np.ndarray  # (N, 3) Hayati beta axis (after theta, alpha)
    o0: np.ndarray  # (N, 3) previous axis frame origin
    ok: np.ndarray  # (N, 3) this axis frame origin


def _link_frames(link, values, state: ChainState, k: int) -> _LinkFrames:
    p = dict(zip(link.kinds, values))
    prev = link.previous_axis_frame
    r0 = stack_times(state.rotations[:, k - 1], prev.rotation)
    theta, alpha = p.get("theta", 0.0), p.get("alpha", 0.0)
    y_tilted = np.array([-np.sin(theta) * np.cos(alpha), np.cos(theta) * np.cos(alpha), np.sin(alpha)])
    x1 = np.array([np.cos(theta), np.sin(theta), 0.0])
    o0 = stack_times(state.rotations[:, k - 1], prev.translation) + state.translations[:, k - 1]
    # The axis frame origin from the link transform itself, not from joint k's frame,
    # which a prismatic joint k has already slid along its axis.
    y1 = np.array([-np.sin(theta), np.cos(theta), 0.0])
    step = p["a"] * x1 + p.get("b", 0.0) * y1 + p.get("d", 0.0) * np.array([0.0, 0.0, 1.0])
    return _LinkFrames(z0=r0[:, :, 2], x1=stack_times(r0, x1), y1=stack_times(r0, y1), y2=stack_times(r0, y_tilted),
                       o0=o0, ok=o0 + stack_times(r0, step))


def _link_columns(link, values, state: ChainState, k: int, points: np.ndarray) -> dict[str, np.ndarray]:
    """Linear columns of one joint's placement parameters (relative to the previous axis)."""
    if link.form == "root":
        return {}
    f = _link_frames(link, values, state, k)
    lever = points - f.ok[:, None, :]
    x1 = f.x1[:, None, :]
    columns = {"a": np.broadcast_to(x1, points.shape), "alpha": cross(x1, lever)}
    if "theta" in link.kinds:
        columns["theta"] = cross(f.z0[:, None, :], points - f.o0[:, None, :])
    if link.form == "dh":
        columns["d"] = np.broadcast_to(f.z0[:, None, :], points.shape)
    else:
        columns["beta"] = cross(f.y2[:, None, :], lever)
    if link.form == "coaxial":
        columns["b"] = np.broadcast_to(f.y1[:, None, :], points.shape)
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
            out[:, :, index["offset"]] = state.axes[:, k]
        if link.form == "root":
            continue
        f = _link_frames(link, phi[block], state, k)
        out[:, :, index["alpha"]] = f.x1
        if "theta" in index:
            out[:, :, index["theta"]] = f.z0
        if "beta" in index:
            out[:, :, index["beta"]] = f.y2
    return out
