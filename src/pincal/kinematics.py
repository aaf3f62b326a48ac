"""Chain kinematics at many configurations, and how each parameter moves the tool.

Everything is evaluated for all rows at once in numpy over Pinocchio's joint
placements: Pinocchio offers no batched kinematics from Python, and one call
per row costs more than the whole batch. The tests hold the results to
Pinocchio's forward kinematics to 1e-12 and the Jacobians to finite
differences.

Layout: a rotation at N rows is kept as its three columns, ``(3, N, 3)``
(``columns[j]`` is axis ``j`` of the frame at every row), so that a product
with a constant placement is one matrix product over all rows and a joint
rotation updates contiguous memory.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pincal.parametrisation import JointLink, Parametrisation


@dataclass(frozen=True)
class JointReadings:
    """Joint readings at N rows with their cosines and sines.

    The encoder offsets are folded into the joint placements, so these do
    not change while the parameters do: a measurement set computes them once.

    Attributes:
        positions: (N, n) readings in chain order [rad] / [m].
        cos: (n, N, 3) cosine of each reading, repeated along the last axis (a
            full-shape factor multiplies several times faster than a broadcast one).
        sin: (n, N, 3) sine of each reading, likewise.
    """

    positions: np.ndarray
    cos: np.ndarray
    sin: np.ndarray

    @classmethod
    def of(cls, joint_positions: np.ndarray) -> JointReadings:
        q = np.atleast_2d(np.asarray(joint_positions, dtype=float))
        by_joint = np.repeat(q.T[:, :, None], 3, axis=2)
        return cls(q, np.cos(by_joint), np.sin(by_joint))

    @property
    def n_rows(self) -> int:
        return self.positions.shape[0]


@dataclass(frozen=True)
class ChainState:
    """Kinematics of the chain at N configurations, in the frame where the URDF root is at ``start``.

    Attributes:
        columns: (n, 3, N, 3) axes of each chain joint frame: ``columns[k, j]`` is axis ``j``.
        origins: (n, N, 3) origin of each chain joint frame [m].
        start: The URDF root's placement in the frame of expression (identity: the root itself).
        placements: The joint placements the chain was evaluated with.
    """

    columns: np.ndarray
    origins: np.ndarray
    start: pin.SE3
    placements: tuple[pin.SE3, ...]

    @property
    def n_rows(self) -> int:
        return self.origins.shape[1]

    @property
    def rotations(self) -> np.ndarray:
        """(N, n, 3, 3) rotation of each chain joint frame (a view)."""
        return self.columns.transpose(2, 0, 3, 1)

    @property
    def translations(self) -> np.ndarray:
        """(N, n, 3) origin of each chain joint frame [m] (a view)."""
        return self.origins.transpose(1, 0, 2)

    def frame_columns(self, k: int) -> np.ndarray:
        """Axes of joint ``k``'s frame, (3, N, 3); ``k = -1`` is the URDF root, (3, 1, 3)."""
        return self.start.rotation.T[:, None, :] if k < 0 else self.columns[k]

    def frame_origin(self, k: int) -> np.ndarray:
        """Origin of joint ``k``'s frame, (N, 3); ``k = -1`` is the URDF root, (1, 3)."""
        return self.start.translation[None, :] if k < 0 else self.origins[k]

    def rotate(self, k: int, vectors: np.ndarray) -> np.ndarray:
        """(V, N, 3) the (V, 3) vectors given in joint ``k``'s frame, in the frame of expression."""
        return rotate(self.frame_columns(k), vectors)

    def transform(self, k: int, points: np.ndarray) -> np.ndarray:
        """(V, N, 3) the (V, 3) points given in joint ``k``'s frame, in the frame of expression."""
        return self.rotate(k, points) + self.frame_origin(k)


def chain_state(
    robot,
    placements: Sequence[pin.SE3],
    readings: JointReadings | np.ndarray,
    base: pin.SE3 | None = None,
) -> ChainState:
    """Every chain joint's frame at each configuration, all rows at once: ``T_k = T_{k-1} M_k J_k(q_k)``.

    Args:
        robot: The robot (its chain joints' axes and types).
        placements: Joint placements of the chain (parent joint -> joint), e.g.
            ``Parametrisation.joint_placements(phi)``.
        readings: The joint readings (or an (N, n) array of them [rad] / [m]).
        base: Express everything in this frame instead of the URDF root
            (the URDF root's placement in it, e.g. the measurement frame).
    """
    if not isinstance(readings, JointReadings):
        readings = JointReadings.of(readings)
    start = pin.SE3.Identity() if base is None else base
    n_rows, n = readings.n_rows, len(robot.chain)
    columns, origins = np.empty((n, 3, n_rows, 3)), np.empty((n, n_rows, 3))
    axes, origin = start.rotation.T[:, None, :], start.translation[None, :]  # (3, 1, 3), (1, 3): still constant
    for k, (joint, placement) in enumerate(zip(robot.chain, placements)):
        origin = origin + rotate(axes, placement.translation[None])[0]
        axes = rotate(axes, placement.rotation.T)
        if joint.prismatic:
            columns[k] = axes
            origins[k] = origin + rotate(axes, joint.axis[None])[0] * readings.positions[:, k : k + 1]
        else:
            _turn(axes, joint.axis, readings.cos[k], readings.sin[k], out=columns[k])
            origins[k] = origin
        axes, origin = columns[k], origins[k]
    return ChainState(columns, origins, start, tuple(placements))


def rotate(axes: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """(V, N, 3) the rotation whose columns are ``axes`` (3, N, 3) applied to (V, 3) local vectors."""
    return (vectors @ axes.reshape(3, -1)).reshape(len(vectors), -1, 3)


def _turn(axes: np.ndarray, axis: np.ndarray, cos: np.ndarray, sin: np.ndarray, out: np.ndarray) -> None:
    """``out`` = the frame ``axes`` turned about its local ``axis`` by angles with these (N, 3) cosines and sines."""
    main = int(np.argmax(np.abs(axis)))
    if abs(axis[main]) == 1.0 and np.count_nonzero(axis) == 1:
        i, j = (main + 1) % 3, (main + 2) % 3
        s = sin * axis[main]  # a negative axis turns the other way
        out[main] = axes[main]
        out[i] = cos * axes[i] + s * axes[j]
        out[j] = cos * axes[j] - s * axes[i]
        return
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    # Rodrigues: R (I + sin K + (1 - cos) K^2); column j of R M is sum_m M[m, j] R[:, m].
    out[...] = axes + sin * rotate(axes, k.T) + (1.0 - cos) * rotate(axes, (k @ k).T)


def tool_points_in_frame(param: Parametrisation, state: ChainState, points: np.ndarray) -> np.ndarray:
    """(N, K, 3) marker points, given (K, 3) in the tool frame [m], in the state's frame."""
    tool = param.robot.tool_in_last_joint
    in_last_joint = points @ tool.rotation.T + tool.translation
    return state.transform(len(param.links) - 1, in_last_joint).transpose(1, 0, 2)


@dataclass(frozen=True)
class ParameterTwists:
    """How the tool moves per unit change of each joint and base parameter, at N rows.

    Parameter ``i`` (the first ``Q`` of the vector: the joint blocks, then
    the base block) moves everything distal to it rigidly: a point ``x``
    moves at ``linear[i] + angular[i] x (x - pivots[pivot_of[i]])``, in the
    chain state's frame, per [m] or [rad] of the parameter.

    Attributes:
        linear: (Q, N, 3) velocity of the pivot point.
        angular: (Q, N, 3) angular velocity.
        pivots: (n, N, 3) the reference points: the origin of the frame each joint's
            parameters are expressed in (the URDF root for the first joint and the base).
        pivot_of: (Q,) each parameter's pivot.
    """

    linear: np.ndarray
    angular: np.ndarray
    pivots: np.ndarray
    pivot_of: np.ndarray

    def point_velocities(self, points: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """(Q, N, K, 3) velocity of each of the (N, K, 3) points, per parameter."""
        lever = (points[None] - self.pivots[:, :, None, :])[self.pivot_of]  # (Q, N, K, 3)
        w, v = self.angular[:, :, None, :], self.linear[:, :, None, :]
        if out is None:
            out = np.empty(lever.shape)
        for c, (a, b) in enumerate(((1, 2), (2, 0), (0, 1))):
            np.multiply(w[..., a], lever[..., b], out=out[..., c])
            out[..., c] -= w[..., b] * lever[..., a]
            out[..., c] += v[..., c]
        return out


def parameter_twists(param: Parametrisation, phi: np.ndarray, state: ChainState, weight: float = 1.0) -> ParameterTwists:
    """The twists of the joint and base parameters at ``phi`` (the state computed with it).

    Each joint's parameters are rigid motions fixed in the frame of the joint
    before it (the base's in the URDF root): their twists are constant
    there, and one product with that frame's axes carries them to every row.

    Args:
        weight: Factor on every twist (the measurement's 1 / sigma).
    """
    n_rows, q = state.n_rows, param.base_slice.stop
    linear, angular = np.empty((q, n_rows, 3)), np.empty((q, n_rows, 3))
    pivot_of = np.empty(q, dtype=int)
    blocks = [(k, link, block) for k, (link, block) in enumerate(zip(param.links, param.joint_slices))]
    for k, link, block in blocks + [(0, None, param.base_slice)]:
        if link is None:  # base: B exp6(delta), delta in the URDF root frame
            local_linear, local_angular = np.eye(6)[:, :3], np.eye(6)[:, 3:]
        else:
            local_linear, local_angular = _local_twists(link, phi[block], state.placements[k])
        axes = state.frame_columns(k - 1)
        linear[block] = rotate(axes, weight * local_linear)
        angular[block] = rotate(axes, weight * local_angular)
        pivot_of[block] = k
    pivots = np.concatenate([np.broadcast_to(state.frame_origin(-1), (1, n_rows, 3)), state.origins[:-1]])
    return ParameterTwists(linear, angular, pivots, pivot_of)


def _local_twists(link: JointLink, values: np.ndarray, placement: pin.SE3) -> tuple[np.ndarray, np.ndarray]:
    """(P_k, 3) linear and angular twists of one joint's parameters in the previous joint's frame.

    About that frame's origin: a turn about the line through ``c`` along
    ``u`` is ``(c x u, u)``, a slide along ``u`` is ``(u, 0)``.
    """
    turn, slide = (lambda u, c: (_cross3(c, u), u)), (lambda u: (u, np.zeros(3)))
    twists = []
    if link.form != "root":
        p = dict(zip(link.kinds, values))
        prev = link.previous_axis_frame
        r, o0 = prev.rotation, prev.translation
        ct, st = np.cos(p.get("theta", 0.0)), np.sin(p.get("theta", 0.0))
        ca, sa = np.cos(p.get("alpha", 0.0)), np.sin(p.get("alpha", 0.0))
        z0, x1, y1 = r[:, 2], r @ np.array([ct, st, 0.0]), r @ np.array([-st, ct, 0.0])
        y2 = r @ np.array([-st * ca, ct * ca, sa])  # Hayati's beta axis, after theta and alpha
        # The axis frame origin from the link transform itself, not from joint k's frame,
        # which a prismatic joint k has already slid along its axis.
        ok = o0 + p["a"] * x1 + p.get("b", 0.0) * y1 + p.get("d", 0.0) * z0
        by_kind = {"theta": lambda: turn(z0, o0), "d": lambda: slide(z0), "a": lambda: slide(x1),
                   "b": lambda: slide(y1), "alpha": lambda: turn(x1, ok), "beta": lambda: turn(y2, ok)}
        twists = [by_kind[kind]() for kind in link.kinds[:-1]]
    axis = placement.rotation @ link.joint.axis  # the joint's own motion leaves its axis in place
    twists.append(slide(axis) if link.joint.prismatic else turn(axis, placement.translation))
    return np.array([t[0] for t in twists]), np.array([t[1] for t in twists])


def _cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` of two 3-vectors (``np.cross`` costs ten times more on these)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
