"""Lower bounds of the distances between collision meshes, from convex shapes (fast: GJK, not mesh traversal).

Two bounds per checked pair, each at most the meshes' distance (less :data:`GJK_SLACK`, GJK's tolerance):

- the distance of the two meshes' convex hulls (a hull holds its mesh);
- the smallest distance between the meshes' convex *pieces*: each mesh's triangles are sorted into
  :data:`SLABS` slabs along its principal axis, and each piece is the hull of its slab's triangles (every
  triangle lies in its piece, so the pieces hold the mesh's surface). Where a link is hollowed (a shoulder's
  cup, an elbow's notch), its hull fills the hollow and the pieces do not: on a UR10, the base and the upper
  arm are 15-20 mm apart in most configurations while their hulls overlap in a fifth of them; their pieces
  stay within 0.2 mm of the meshes' distance.

A shape that is not a mesh (a box, a cylinder) is its own hull and piece. Hulls come from qhull through coal.
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.model.collision import SelfCollision
from pincal.model.robot import Robot

#: Slabs per mesh along its principal axis.
SLABS = 4
#: Taken off GJK's distances [m]: at its default tolerance they land within about 3e-5 m of the true one.
GJK_SLACK = 1e-4


@dataclass(frozen=True, eq=False)
class ConvexBounds:
    """The convex shapes of a collision model's checked pairs.

    Attributes:
        robot: The robot.
        hulls: One hull per geometry, the checked pairs in the collision model's order.
        pieces: The pieces of every geometry; its pairs are those of the checked pairs' pieces, grouped.
        ranges: (P, 2) for each checked pair, the first and past-the-last index of its pairs in ``pieces``.
    """

    robot: Robot
    hulls: pin.GeometryModel
    pieces: pin.GeometryModel
    ranges: np.ndarray

    @classmethod
    def of(cls, collision: SelfCollision, slabs: int = SLABS) -> "ConvexBounds":
        geometry = collision.geometry
        hulls, pieces = pin.GeometryModel(), pin.GeometryModel()
        members = []
        for item in geometry.geometryObjects:
            hull = item.copy()
            hull.geometry = _hull(item.geometry)
            hulls.addGeometryObject(hull)
            ids = []
            for k, shape in enumerate(_pieces(item.geometry, slabs)):
                piece = item.copy()
                piece.name, piece.geometry = f"{item.name}/{k}", shape
                ids.append(pieces.addGeometryObject(piece))
            members.append(ids)
        ranges = []
        for pair in geometry.collisionPairs:
            hulls.addCollisionPair(pair)
            start = len(pieces.collisionPairs)
            for a in members[pair.first]:
                for b in members[pair.second]:
                    pieces.addCollisionPair(pin.CollisionPair(a, b))
            ranges.append((start, len(pieces.collisionPairs)))
        return cls(collision.robot, hulls, pieces, np.array(ranges, dtype=int).reshape(-1, 2))

    def evaluator(self) -> "BoundsAt":
        return BoundsAt(self)


class BoundsAt:
    """The bounds at chain readings, with data of its own (nothing shared is changed)."""

    def __init__(self, bounds: ConvexBounds) -> None:
        self.bounds = bounds
        model = bounds.robot.model
        self.data = model.createData()
        self.hull_data, self.piece_data = bounds.hulls.createData(), bounds.pieces.createData()

    def hulls(self, configuration: np.ndarray, pairs: np.ndarray) -> np.ndarray:
        """(len(pairs),) the hulls' distances [m] of the checked ``pairs`` at a configuration of the full model."""
        robot, hulls = self.bounds.robot, self.bounds.hulls
        pin.updateGeometryPlacements(robot.model, self.data, hulls, self.hull_data, configuration)
        return np.array([pin.computeDistance(hulls, self.hull_data, int(p)).min_distance for p in pairs]) - GJK_SLACK

    def pieces(self, configuration: np.ndarray, pairs: np.ndarray) -> np.ndarray:
        """(len(pairs),) the smallest distance [m] between the pieces of each of the checked ``pairs``."""
        robot, pieces = self.bounds.robot, self.bounds.pieces
        pin.updateGeometryPlacements(robot.model, self.data, pieces, self.piece_data, configuration)
        return np.array([min(pin.computeDistance(pieces, self.piece_data, k).min_distance
                             for k in range(*self.bounds.ranges[p])) for p in pairs]) - GJK_SLACK


def _hull(shape):
    if not isinstance(shape, coal.BVHModelBase):
        return shape
    mesh = shape.clone()
    mesh.buildConvexHull(False, "Qt")
    return mesh.convex


def _pieces(shape, slabs: int) -> list:
    """The convex pieces of a mesh (see the module's docstring); a shape that is not a mesh is its own."""
    if not isinstance(shape, coal.BVHModelBase) or shape.num_tris < 4 * slabs:
        return [_hull(shape)]
    vertices = np.asarray(shape.vertices(), float)
    triangles = np.array([[shape.tri_indices(i)[k] for k in range(3)] for i in range(shape.num_tris)])
    centre = vertices.mean(axis=0)
    axis = np.linalg.svd(vertices - centre, full_matrices=False)[2][0]
    along = (vertices[triangles].mean(axis=1) - centre) @ axis
    edges = np.quantile(along, np.linspace(0.0, 1.0, slabs + 1))
    slab = np.clip(np.searchsorted(edges, along, side="right") - 1, 0, slabs - 1)
    out = []
    for k in range(slabs):
        points = vertices[np.unique(triangles[slab == k])]
        piece = coal.BVHModelOBBRSS()
        piece.beginModel(0, len(points))
        piece.addVertices(np.asfortranarray(points))
        piece.endModel()
        try:
            piece.buildConvexHull(False, "Qt")
        except Exception:  # a flat slab has no hull of its own (qhull refuses it): the mesh's hull holds it
            return [_hull(shape)]
        out.append(piece.convex)
    return out
