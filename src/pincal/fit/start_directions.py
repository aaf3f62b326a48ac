"""Closed-form starts for direction measurements: bearings triangulated into points, images into poses.

The campaign's start (:func:`pincal.fit.start.initial_campaign`) registers
measured points and poses. Angles and pixels are neither, so each such
model gets a stand-in of the same session and the same parameter needs:

* Bearings: the first two stations' relative orientation from the targets
  sighted by both (the eight-point algorithm on unit directions, the
  essential matrix ``E = [t]x R`` with ``d_2 . E d_1 = 0``), the targets
  triangulated in the first station's frame with a unit baseline, then the
  scale that best fits the nominal arm (a similarity registration of the
  triangulated targets on the nominal tool, alternated with the marker
  points). Every further station is oriented on the first the same way.
  Rows of two stations are the same pose when their joint readings are equal.
* Images (see :mod:`pincal.measurements.image`): the target's pose in the
  camera frame per image by PnP, turned into the measured frame's pose in
  the measurement frame (the hand-eye start is then the registration of
  these poses).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from pincal.errors import DataError
from pincal.model.kinematics import chain_state
from pincal.measurements import is_kind
from pincal.measurements.position import PositionMeasurements
from pincal.fit.registration import points_given_base
from pincal.model.robot import Robot
from pincal.transforms import se3

if TYPE_CHECKING:
    from pincal.measurements.bearing import Bearings

#: Sightings two stations must share to be oriented on each other.
MIN_SHARED_SIGHTINGS = 8


def start_models(robot: Robot, models: Sequence) -> tuple:
    """The models with each direction model replaced by its stand-in for the start (others as given)."""
    bearings = [m for m in models if is_kind(m, "Bearings")]
    stand_ins = _bearing_stand_ins(robot, bearings) if bearings else {}
    out = []
    for model in models:
        if id(model) in stand_ins:
            out.append(stand_ins[id(model)])
        elif hasattr(model, "start_poses"):
            out.append(model.start_poses())
        else:
            out.append(model)
    return tuple(out)


def _bearing_stand_ins(robot: Robot, bearings: list[Bearings]) -> dict[int, PositionMeasurements]:
    """Per bearing model (by id), its targets in its station frame as if measured [m] (NaN where not placed)."""
    reference, others = bearings[0], [m for m in bearings[1:] if m.session != bearings[0].session]
    if not others:
        raise DataError("bearing rows from one station give no start: sight the targets from two stations or more")
    placed = np.full(reference.angles.shape[:2] + (3,), np.nan)
    out = {}
    for other in others:
        mine, theirs = _shared_rows(reference, other)
        a, b = reference.directions()[mine], other.directions()[theirs]
        both = np.all(np.isfinite(a), axis=2) & np.all(np.isfinite(b), axis=2)
        if both.sum() < MIN_SHARED_SIGHTINGS:
            raise DataError(f"stations '{reference.session or 'default'}' and '{other.session or 'default'}' share "
                            f"{int(both.sum())} sightings of the same target at the same joint readings: "
                            f"{MIN_SHARED_SIGHTINGS} or more are needed to orient them on each other")
        rotation, translation = relative_orientation(a[both], b[both])
        points = np.full(a.shape, np.nan)
        points[both] = triangulate(a[both], b[both], rotation, translation)
        scale = arm_scale(robot, reference.joint_positions[mine], points)
        points *= scale
        if np.isnan(placed).all():
            placed[mine] = points
        theirs_points = np.full(other.angles.shape[:2] + (3,), np.nan)
        theirs_points[theirs] = points @ rotation.T + scale * translation
        out[id(other)] = _as_points(other, theirs_points)
    out[id(reference)] = _as_points(reference, placed)
    return out


def _as_points(model: Bearings, points: np.ndarray) -> PositionMeasurements:
    return PositionMeasurements(model.joint_positions, points, 1.0, session=model.session)


def _shared_rows(a: Bearings, b: Bearings) -> tuple[np.ndarray, np.ndarray]:
    """Indices of rows of ``a`` and ``b`` at equal joint readings."""
    index = {row.tobytes(): i for i, row in enumerate(np.asarray(b.joint_positions, float))}
    pairs = [(i, index[row.tobytes()]) for i, row in enumerate(np.asarray(a.joint_positions, float))
             if row.tobytes() in index]
    if not pairs:
        return np.zeros(0, int), np.zeros(0, int)
    mine, theirs = np.array(pairs).T
    return mine, theirs


def relative_orientation(first: np.ndarray, second: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation ``R`` and unit translation ``t`` with ``X_2 = R X_1 + t``, from (M, 3) unit directions of M targets.

    The eight-point algorithm on the unit directions (no image plane), the
    essential matrix projected on its manifold, and of its four
    decompositions the one that puts the most targets in front of both.
    """
    design = np.einsum("ni,nj->nij", second, first).reshape(-1, 9)
    essential = np.linalg.svd(design)[2][-1].reshape(3, 3)
    u, _, vt = np.linalg.svd(essential)
    w = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    best, chosen = -1, None
    for rotation in (u @ w @ vt, u @ w.T @ vt):
        rotation = rotation * np.sign(np.linalg.det(rotation))
        for translation in (u[:, 2], -u[:, 2]):
            depths = _depths(first, second, rotation, translation)
            ahead = int(np.sum((depths[:, 0] > 0) & (depths[:, 1] > 0)))
            if ahead > best:
                best, chosen = ahead, (rotation, translation)
    return chosen


def triangulate(first: np.ndarray, second: np.ndarray, rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """(M, 3) targets in the first frame closest to both rays (``X_2 = R X_1 + t``)."""
    return _depths(first, second, rotation, translation)[:, :1] * first


def _depths(first, second, rotation, translation) -> np.ndarray:
    """(M, 2) ranges along each ray: least squares of ``l1 d1 - l2 R^T d2 = -R^T t``."""
    back = second @ rotation  # rows: R^T d2
    a = np.stack([first, -back], axis=2)  # (M, 3, 2)
    normal = np.einsum("mki,mkj->mij", a, a)
    right = np.einsum("mki,k->mi", a, -(rotation.T @ translation))
    return np.linalg.solve(normal, right[..., None])[..., 0]


def arm_scale(robot: Robot, joint_positions: np.ndarray, points: np.ndarray, iterations: int = 100) -> float:
    """The factor ``s`` that best makes ``s * points`` (N, K, 3; NaN unplaced) a rigid image of the nominal tool.

    Alternates a similarity registration of the nominal tool points on the
    targets with a least-squares fit of the tool points (as the rigid
    registration of :mod:`pincal.fit.registration` does).
    """
    state = chain_state(robot, robot.nominal_placements(), joint_positions)
    tool = robot.tool_in_last_joint
    rotations = state.rotations[:, -1] @ tool.rotation
    translations = state.rotations[:, -1] @ tool.translation + state.translations[:, -1]
    seen = np.all(np.isfinite(points), axis=2)
    markers, scale = np.zeros((points.shape[1], 3)), 1.0
    for _ in range(iterations):
        in_root = np.einsum("nij,kj->nki", rotations, markers) + translations[:, None]
        factor, base = _similarity(in_root[seen], points[seen])
        markers = points_given_base(rotations, translations, points / factor, seen, base)
        if abs(1.0 / factor / scale - 1.0) < 1e-12:
            break
        scale = 1.0 / factor
    return scale


def _similarity(source: np.ndarray, target: np.ndarray):
    """Umeyama's ``target ~ c (R source + t)``: the factor ``c`` and the rigid part ``(R, t)``."""
    cs, ct = source.mean(axis=0), target.mean(axis=0)
    h = (source - cs).T @ (target - ct)
    u, singular, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    rotation = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    factor = float((singular * np.array([1.0, 1.0, d])).sum() / np.sum((source - cs) ** 2))
    return factor, se3(rotation, (ct / factor) - rotation @ cs)
