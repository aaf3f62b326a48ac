"""Chain kinematics at many configurations, all rows at once.

Everything is evaluated in numpy over Pinocchio's joint placements:
Pinocchio offers no batched kinematics from Python, and one call per row
costs more than the whole batch. The tests hold the results to Pinocchio's
forward kinematics to 1e-12.

Layout, component-major: a vector at N rows is ``(3, N)`` and a rotation is
its three columns, ``(3, 3, N)`` (``axes[j, c]`` is component ``c`` of axis
``j`` at every row), so that a product with constant vectors is one matrix
product over all rows and every elementwise update runs over contiguous rows.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from pincal.records import dataclass

if TYPE_CHECKING:  # annotations only: compensation evaluates chains without any parametrisation
    from pincal.model.parametrisation import Parametrisation


@dataclass(frozen=True, eq=False, repr=False)  # arrays: neither compared nor printed
class JointReadings:
    """Joint readings at N rows with their cosines and sines.

    The encoder offsets are folded into the joint placements, so these do
    not change while the parameters do: a measurement set computes them once.

    Attributes:
        by_joint: (n, N) readings [rad] / [m], one contiguous row per chain joint.
        cos: (n, N) cosine of each reading.
        sin: (n, N) sine of each reading.
    """

    by_joint: np.ndarray
    cos: np.ndarray
    sin: np.ndarray

    @classmethod
    def of(cls, joint_positions: np.ndarray) -> JointReadings:
        q = np.atleast_2d(np.asarray(joint_positions, dtype=float))
        by_joint = np.ascontiguousarray(q.T)
        return cls(by_joint, np.cos(by_joint), np.sin(by_joint))

    @property
    def n_rows(self) -> int:
        return self.by_joint.shape[1]

    def corrected(self, corrections: np.ndarray) -> JointReadings:
        """The readings plus small (n, N) corrections (joint errors), by the angle-sum formulas.

        ``cos(q + d) = cos q cos d - sin q sin d``: the sines and cosines of the
        readings are kept, so only those of the corrections are computed.
        """
        cos_d, sin_d = np.cos(corrections), np.sin(corrections)
        return JointReadings(self.by_joint + corrections, self.cos * cos_d - self.sin * sin_d,
                             self.sin * cos_d + self.cos * sin_d)


@dataclass(frozen=True, eq=False, repr=False)  # arrays: neither compared nor printed
class ChainState:
    """Kinematics of the chain at N configurations, in the frame where the URDF root is at ``start``.

    Attributes:
        axes: (n, 3, 3, N) axes of each chain joint frame: ``axes[k, j]`` is axis ``j`` (3, N).
        origins: (n, 3, N) origin of each chain joint frame [m].
        start: The URDF root's placement in the frame of expression (identity: the root itself).
    """

    axes: np.ndarray
    origins: np.ndarray
    start: pin.SE3

    @property
    def n_rows(self) -> int:
        return self.origins.shape[2]

    @property
    def rotations(self) -> np.ndarray:
        """(N, n, 3, 3) rotation of each chain joint frame (a view)."""
        return self.axes.transpose(3, 0, 2, 1)

    @property
    def translations(self) -> np.ndarray:
        """(N, n, 3) origin of each chain joint frame [m] (a view)."""
        return self.origins.transpose(2, 0, 1)

    def frame_axes(self, k: int) -> np.ndarray:
        """Axes of joint ``k``'s frame, (3, 3, N); ``k = -1`` is the URDF root, (3, 3, 1)."""
        return self.start.rotation.T[:, :, None] if k < 0 else self.axes[k]

    def frame_origin(self, k: int) -> np.ndarray:
        """Origin of joint ``k``'s frame, (3, N); ``k = -1`` is the URDF root, (3, 1)."""
        return self.start.translation[:, None] if k < 0 else self.origins[k]

    def rotate(self, k: int, vectors: np.ndarray) -> np.ndarray:
        """(V, 3, N) the (V, 3) vectors given in joint ``k``'s frame, in the frame of expression."""
        return rotate(self.frame_axes(k), vectors)

    def transform(self, k: int, points: np.ndarray) -> np.ndarray:
        """(V, 3, N) the (V, 3) points given in joint ``k``'s frame, in the frame of expression."""
        return self.rotate(k, points) + self.frame_origin(k)


def chain_state(
    robot,
    placements: Sequence[pin.SE3] | tuple[np.ndarray, np.ndarray],
    readings: JointReadings | np.ndarray,
    base: pin.SE3 | None = None,
) -> ChainState:
    """Every chain joint's frame at each configuration, all rows at once: ``T_k = T_{k-1} M_k J_k(q_k)``.

    Args:
        robot: The robot (its chain joints' axes and types).
        placements: Joint placements of the chain (parent joint -> joint), e.g.
            ``Parametrisation.joint_placements(phi)``, or as (n, 3, 3) rotations and
            (n, 3) translations, e.g. ``Parametrisation.placement_arrays(phi)``.
        readings: The joint readings (or an (N, n) array of them [rad] / [m]).
        base: Express everything in this frame instead of the URDF root
            (the URDF root's placement in it, e.g. the measurement frame).
    """
    if not isinstance(readings, JointReadings):
        readings = JointReadings.of(readings)
    start = pin.SE3.Identity() if base is None else base
    n_rows, n = readings.n_rows, len(robot.chain)
    axes_out, origins = np.empty((n, 3, 3, n_rows)), np.empty((n, 3, n_rows))
    axes, origin = start.rotation.T[:, :, None], start.translation[:, None]  # (3, 3, 1), (3, 1): still constant
    rotations, translations = _as_arrays(placements)
    # Each placement as one (4, 3) product: its rotation's columns carry the axes, its translation moves the origin.
    carried = np.concatenate([rotations.transpose(0, 2, 1), translations[:, None]], axis=1)
    joint_axes = np.array([joint.axis for joint in robot.chain], dtype=float)
    main = np.argmax(np.abs(joint_axes), axis=1)
    aligned = (np.count_nonzero(joint_axes, axis=1) == 1) & (np.abs(joint_axes).max(axis=1) == 1.0)
    for k, joint in enumerate(robot.chain):
        moved = (carried[k] @ axes.reshape(3, -1)).reshape(4, 3, -1)
        origin = origin + moved[3]
        axes = moved[:3]
        if joint.prismatic:
            axes_out[k] = axes
            origins[k] = origin + rotate(axes, joint.axis[None])[0] * readings.by_joint[k]
        else:
            _turn(axes, joint.axis, readings.cos[k], readings.sin[k], axes_out[k], int(main[k]) if aligned[k] else None)
            origins[k] = origin
        axes, origin = axes_out[k], origins[k]
    return ChainState(axes_out, origins, start)


def _as_arrays(placements) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3, 3) rotations and (n, 3) translations of joint placements given as Pinocchio's or as those arrays."""
    if isinstance(placements[0], pin.SE3):
        return np.array([m.rotation for m in placements]), np.array([m.translation for m in placements])
    return placements


def measurement_frame_state(
    cache: dict, param: Parametrisation, phi: np.ndarray, joint_positions: np.ndarray, payload: np.ndarray | None = None
) -> ChainState:
    """The chain state in the measurement frame at ``phi``, kept in ``cache`` for the last ``phi``.

    A solver evaluates the cost at a new point and then linearises at the
    same point: a measurement model keeps one cache so that the kinematics
    are computed once for both, and the sines and cosines of its readings
    (and the features of its joint errors) once for all. With joint errors
    the chain is driven by ``reading + features @ weights`` (offsets are in
    the placements). ``payload``: (N,) masses [kg] per row, if the data gives them.
    """
    if "readings" not in cache:
        cache["readings"] = JointReadings.of(joint_positions)
    key = (id(param), phi.tobytes())
    if cache.get("key") != key:
        readings = cache["readings"]
        if param.has_joint_errors:
            features = joint_error_features(cache, param, joint_positions, payload)
            readings = readings.corrected(param.joint_corrections(phi, features))
        state = chain_state(param.robot, param.placement_arrays(phi), readings, param.base_placement(phi))
        cache.update(key=key, state=state)
    return cache["state"]


def joint_error_features(
    cache: dict, param: Parametrisation, joint_positions: np.ndarray, payload: np.ndarray | None = None
) -> np.ndarray:
    """(T, N) the features of ``param``'s joint error weights at these rows, kept in ``cache`` per set of terms."""
    key = (param.error_models, param.error_terms)
    if cache.get("features_key") != key:
        cache.update(features_key=key, features=param.error_features(joint_positions, payload))
    return cache["features"]


def add_joint_error_columns(param: Parametrisation, transposed: np.ndarray, features: np.ndarray) -> None:
    """Fill the joint error rows of a transposed Jacobian (P, N, ...) from its encoder offset rows.

    A weight moves its joint's angle by its feature per unit, exactly as the
    offset does per unit: its column is the offset's times the feature, row by row.
    """
    if not param.has_joint_errors:
        return
    shape = features.shape + (1,) * (transposed.ndim - 2)
    transposed[param.error_slice] = transposed[param.error_offset_rows] * features.reshape(shape)


def rotate(axes: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """(V, 3, N) the rotation with ``axes`` (3, 3, N) applied to (V, 3) local vectors: one matrix product."""
    return (vectors @ axes.reshape(3, -1)).reshape(len(vectors), 3, -1)


def _turn(axes: np.ndarray, axis: np.ndarray, cos: np.ndarray, sin: np.ndarray, out: np.ndarray,
          main: int | None = None) -> None:
    """``out`` = the frame ``axes`` turned about its local ``axis`` by angles with these (N,) cosines and sines.

    ``main``: the one nonzero component of ``axis``, if it has only one (a turn about a frame axis).
    """
    if main is not None:
        i, j = (main + 1) % 3, (main + 2) % 3
        s = sin if axis[main] > 0 else -sin  # a negative axis turns the other way
        out[main] = axes[main]
        np.multiply(cos, axes[i], out=out[i])
        out[i] += s * axes[j]
        np.multiply(cos, axes[j], out=out[j])
        out[j] -= s * axes[i]
        return
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    # Rodrigues: R (I + sin K + (1 - cos) K^2); axis j of R M is sum_m M[m, j] R[:, m].
    out[...] = axes + sin * rotate(axes, k.T) + (1.0 - cos) * rotate(axes, (k @ k).T)


def tool_points_in_frame(param: Parametrisation, state: ChainState, points: np.ndarray) -> np.ndarray:
    """(K, 3, N) marker points, given (K, 3) in the tool frame [m], in the state's frame."""
    tool = param.robot.tool_in_last_joint
    return state.transform(len(param.links) - 1, points @ tool.rotation.T + tool.translation)
