"""Small rigid-transform helpers (single and batched) used across pincal."""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def se3(rotation: np.ndarray | None = None, translation: np.ndarray | None = None) -> pin.SE3:
    """An SE3 from an optional rotation matrix and translation vector."""
    r = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    t = np.zeros(3) if translation is None else np.asarray(translation, dtype=float)
    return pin.SE3(r, t)


def quaternion_xyzw(rotation: np.ndarray) -> np.ndarray:
    """The unit quaternion (x, y, z, w) of a rotation matrix, with w >= 0 (the files' convention)."""
    q = np.asarray(pin.Quaternion(np.asarray(rotation, dtype=float)).coeffs())
    return q if q[3] >= 0 else -q


def joint_motion(axis: np.ndarray, value: float, prismatic: bool) -> pin.SE3:
    """The joint's own motion: rotation about / translation along ``axis``."""
    if prismatic:
        return se3(translation=np.asarray(axis) * value)
    return se3(rotation=pin.exp3(np.asarray(axis) * value))


def kabsch(source: np.ndarray, target: np.ndarray) -> pin.SE3:
    """The rigid transform ``T`` minimising ``sum |T source_i - target_i|^2``.

    Args:
        source: (N, 3) points in the frame being placed.
        target: (N, 3) the same points in the reference frame.

    Returns:
        The placement of the source frame in the target frame.
    """
    cs, ct = source.mean(axis=0), target.mean(axis=0)
    h = (source - cs).T @ (target - ct)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    rotation = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return se3(rotation, ct - rotation @ cs)


def log3_rows(rotations: np.ndarray) -> np.ndarray:
    """(N, 3) rotation vectors [rad] of (N, 3, 3) rotation matrices (Pinocchio's ``log3`` near pi)."""
    r = rotations
    skew = np.empty((len(r), 3))
    skew[:, 0] = r[:, 2, 1] - r[:, 1, 2]
    skew[:, 1] = r[:, 0, 2] - r[:, 2, 0]
    skew[:, 2] = r[:, 1, 0] - r[:, 0, 1]
    skew *= 0.5
    sine = np.sqrt(np.einsum("ni,ni->n", skew, skew))
    cosine = 0.5 * (r[:, 0, 0] + r[:, 1, 1] + r[:, 2, 2] - 1.0)
    angle = np.arctan2(sine, cosine)
    # angle / sin(angle) is 1 at zero; as a ratio of the computed values it stays exact for tiny angles.
    safe = sine > 1e-300
    skew *= np.where(safe, angle / np.where(safe, sine, 1.0), 1.0)[:, None]
    if (cosine < -0.99).any():  # near pi the skew part loses the axis: ask Pinocchio
        for i in np.flatnonzero(cosine < -0.99):
            skew[i] = pin.log3(r[i])
    return skew
