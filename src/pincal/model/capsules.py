"""Bounding capsules of a collision model, and their distances for many configurations at once.

Each collision geometry is wrapped in a capsule (a segment and a radius) in its joint's frame: along the
principal axis of its mesh's vertices (or of the corners of its bounding box, for other shapes), with the
radius the largest distance of those points from the segment. A capsule is convex and holds every vertex, so
it holds the mesh (inside the vertices' convex hull) or the box: the distance of two capsules is a lower
bound of the distance of the geometries they wrap. Its use is speed: numpy gives the distances of every
checked pair in thousands of configurations in milliseconds, where an exact mesh check takes microseconds
per pair and configuration; the exact check (coal, :mod:`pincal.model.path_collision`) is needed only where
two capsules come close, and an optimiser gets a smooth distance to keep.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.model.collision import SelfCollision
from pincal.model.robot import Robot


@dataclass(frozen=True, eq=False)
class Capsules:
    """The capsules of a collision model's geometries and its checked pairs.

    Attributes:
        robot: The robot (its full model: chain joints move, the others stay at neutral).
        joints: (G,) each geometry's joint in the full model.
        ends: (G, 2, 3) each capsule's segment ends in its joint's frame [m].
        radii: (G,) [m].
        pairs: (P, 2) the geometries of each checked pair, in the collision model's order.
    """

    robot: Robot
    joints: np.ndarray
    ends: np.ndarray
    radii: np.ndarray
    pairs: np.ndarray

    @classmethod
    def of(cls, collision: SelfCollision) -> "Capsules":
        geometry = collision.geometry
        joints, ends, radii = [], [], []
        for item in geometry.geometryObjects:
            segment, radius = _capsule(_points(item))
            joints.append(item.parentJoint)
            ends.append(segment)
            radii.append(radius)
        pairs = np.array([(p.first, p.second) for p in geometry.collisionPairs], dtype=int).reshape(-1, 2)
        return cls(collision.robot, np.array(joints, dtype=int), np.array(ends).reshape(-1, 2, 3), np.array(radii),
                   pairs)

    def joint_frames(self, joint_positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:func:`joint_frames` of the robot."""
        return joint_frames(self.robot, joint_positions)

    def pair_distances(self, joint_positions: np.ndarray) -> np.ndarray:
        """(N, P) per configuration and checked pair, the distance of the two capsules [m] (negative where they
        overlap): at most the distance of the two geometries."""
        rotations, origins = self.joint_frames(joint_positions)
        frames_r, frames_p = rotations[:, self.joints], origins[:, self.joints]  # (N, G, 3, 3), (N, G, 3)
        world = np.einsum("ngij,gkj->ngki", frames_r, self.ends, optimize=True) + frames_p[:, :, None, :]  # (N, G, 2, 3)
        first, second = self.pairs[:, 0], self.pairs[:, 1]
        gap = segment_distances(world[:, first, 0], world[:, first, 1], world[:, second, 0], world[:, second, 1])
        return gap - self.radii[first] - self.radii[second]


def joint_frames(robot: Robot, joint_positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, J, 3, 3) rotations and (N, J, 3) origins [m] of every joint frame of the full model in the root
    frame, for chain readings (N, n): forward kinematics in numpy, the same as Pinocchio's."""
    model = robot.model
    q = np.atleast_2d(np.asarray(joint_positions, float))
    count = len(q)
    chain = {model.getJointId(j.name): (k, j) for k, j in enumerate(robot.chain)}
    rotations = np.empty((count, model.njoints, 3, 3))
    origins = np.empty((count, model.njoints, 3))
    rotations[:, 0], origins[:, 0] = np.eye(3), 0.0
    for i in range(1, model.njoints):
        parent = model.parents[i]
        placement = model.jointPlacements[i]
        rotation = np.broadcast_to(placement.rotation, (count, 3, 3))
        offset = np.broadcast_to(placement.translation, (count, 3))
        if i in chain:
            k, joint = chain[i]
            if joint.prismatic:
                offset = offset + (placement.rotation @ joint.axis)[None, :] * q[:, k:k + 1]
            else:
                rotation = rotation @ _turns(joint.axis, q[:, k])
        rotations[:, i] = rotations[:, parent] @ rotation
        origins[:, i] = origins[:, parent] + (rotations[:, parent] @ offset[:, :, None])[:, :, 0]
    return rotations, origins


def segment_distances(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray) -> np.ndarray:
    """(...) the distance between segments ``a0 a1`` and ``b0 b1`` (each (..., 3)), elementwise: the closest
    points by clamped parameters (the classic construction; a zero-length segment is a point)."""
    d1, d2, r = a1 - a0, b1 - b0, a0 - b0

    def dot(x, y):  # (three products beat a reduction over an axis of 3)
        return x[..., 0] * y[..., 0] + x[..., 1] * y[..., 1] + x[..., 2] * y[..., 2]

    a, e = np.maximum(dot(d1, d1), 1e-24), np.maximum(dot(d2, d2), 1e-24)
    b, c, f = dot(d1, d2), dot(d1, r), dot(d2, r)
    denominator = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denominator > 1e-12 * a * e, np.clip((b * f - c * e) / denominator, 0.0, 1.0), 0.0)
        t = (b * s + f) / e
        s = np.where(t < 0.0, np.clip(-c / a, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / a, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    gap = r + s[..., None] * d1 - t[..., None] * d2
    return np.sqrt(dot(gap, gap))


def _turns(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations by ``angles`` (N,) [rad] about the unit ``axis`` (Rodrigues)."""
    x, y, z = axis / np.linalg.norm(axis)
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    s, c = np.sin(angles)[:, None, None], np.cos(angles)[:, None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def _points(item: pin.GeometryObject) -> np.ndarray:
    """(m, 3) points in the joint's frame whose convex hull holds the geometry: a mesh's vertices, else the
    corners of the shape's bounding box."""
    shape = item.geometry
    vertices = getattr(shape, "vertices", None)
    if callable(vertices):
        points = np.asarray(vertices(), float).reshape(-1, 3)
    else:
        box = shape.clone()
        box.computeLocalAABB()
        low, high = np.asarray(box.aabb_local.min_), np.asarray(box.aabb_local.max_)
        points = np.array([[(low, high)[i >> k & 1][k] for k in range(3)] for i in range(8)])
    return points @ item.placement.rotation.T + item.placement.translation


def _capsule(points: np.ndarray) -> tuple[np.ndarray, float]:
    """A capsule holding ``points``: the segment along their principal axis, shortened at both ends by their
    largest distance from that axis, and the radius that then holds every point."""
    centre = points.mean(axis=0)
    spread = points - centre
    axis = np.linalg.svd(spread, full_matrices=False)[2][0] if len(points) > 1 else np.array([1.0, 0.0, 0.0])
    along = spread @ axis
    across = float(np.max(np.linalg.norm(spread - np.outer(along, axis), axis=1)))
    low, high = along.min() + across, along.max() - across
    if low > high:
        low = high = 0.5 * (along.min() + along.max())
    segment = np.array([centre + low * axis, centre + high * axis])
    reach = segment_distances(points, points, np.broadcast_to(segment[0], points.shape),
                              np.broadcast_to(segment[1], points.shape))
    return segment, float(reach.max())
