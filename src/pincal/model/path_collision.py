"""Self-collision along a whole path, not only at its samples.

The bound. Two bodies' distance changes no faster than the speed of one
relative to the other. Only the joints between them in the kinematic tree
move one relative to the other (a joint both hang from moves them
together); chain joint ``j`` moves a point of the body hanging from it at
``|qd_j|`` times the point's distance to its axis (revolute), or at
``|qd_j|`` (prismatic). That distance is at most the sum of the joint
offsets from ``j`` to the body (a prismatic joint between them at its
longest travel) plus the geometry's reach from its joint's origin (its
bounding sphere), whatever the configuration: so a pair's distance changes
at most at ``V = sum_j |qd_j|max lever_j`` (:attr:`PathCollision.levers`).
Between two instants ``L`` apart with distances ``d0`` and ``d1``, the
distance stays above ``(d0 + d1 - V L) / 2``: the interval keeps the
clearance ``c`` when ``d0 + d1 >= 2 c + V L``.

The check of a periodic path, per checked pair (the pairs of
:func:`pincal.model.collision.self_collision`):

1. One period sampled at a spacing where ``V L / 2`` is at most
   :data:`SAMPLING_MARGIN` for the fastest pair.
2. Lower bounds of the distance at every sample: the pair's bounding
   capsules (:mod:`pincal.model.capsules`, numpy, every sample at once);
   where those come within the margin, the distance of the meshes' convex
   hulls, then of their convex pieces (:mod:`pincal.model.convex_pieces`:
   coal's GJK, microseconds, where a mesh distance takes a millisecond).
3. Every interval between samples is proven by the inequality above;
   one that is not is halved, with the bound at its middle, up to
   :data:`REFINEMENTS` times (conservative advancement).
4. An interval the convex shapes cannot prove is decided on the meshes
   themselves: coal's collision check with the interval's margin as its
   security margin at both ends, halved likewise.

A path that passes keeps ``clearance`` between every checked pair at every instant.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.model.capsules import Capsules
from pincal.model.collision import SelfCollision
from pincal.model.convex_pieces import ConvexBounds
from pincal.model.robot import Robot

#: Distance every checked pair keeps at every instant of a path [m].
CLEARANCE = 0.005
#: Largest margin the sampling may add to the clearance [m]: sets the spacing of the samples.
SAMPLING_MARGIN = 0.03
#: Halvings of an interval the sampling bound does not prove at once.
REFINEMENTS = 4


@dataclass(frozen=True, eq=False)
class PathCollision:
    """The path check of a collision model (see the module's docstring).

    Attributes:
        collision: The checked pairs and their meshes.
        capsules: Their bounding capsules.
        convex: Their convex hulls and pieces.
        levers: (pairs, n) per checked pair and chain joint, the largest rate of change of the pair's
            distance per unit joint speed [m/rad, m/m] (0 for a joint both bodies hang from).
        clearance: Distance kept at every instant [m].
    """

    collision: SelfCollision
    capsules: Capsules
    convex: ConvexBounds
    levers: np.ndarray
    clearance: float = CLEARANCE

    @classmethod
    def of(cls, collision: SelfCollision, clearance: float = CLEARANCE) -> "PathCollision":
        robot, geometry = collision.robot, collision.geometry
        rows = []
        for pair in geometry.collisionPairs:
            first, second = (geometry.geometryObjects[i] for i in (pair.first, pair.second))
            a = point_levers(robot, first.parentJoint, _reach(first))
            b = point_levers(robot, second.parentJoint, _reach(second))
            # a joint both hang from moves them together: only the joints between them count
            rows.append(np.where((a > 0) & ~(b > 0), a, 0.0) + np.where((b > 0) & ~(a > 0), b, 0.0))
        levers = np.array(rows).reshape(len(rows), robot.n_joints)
        return cls(collision, Capsules.of(collision), ConvexBounds.of(collision), levers, clearance)

    @property
    def pair_names(self) -> list[tuple[str, str]]:
        objects = self.collision.geometry.geometryObjects
        return [(objects[p.first].name, objects[p.second].name) for p in self.collision.geometry.collisionPairs]

    def spacing(self, speeds: np.ndarray, sampling_margin: float = SAMPLING_MARGIN) -> float:
        """The sample spacing [s] at which no pair's margin exceeds the clearance by more than ``sampling_margin``
        [m], for joint speeds up to ``speeds`` (n,) [rad/s, m/s] (inf when nothing moves)."""
        fastest = float(np.max(self.levers @ np.abs(speeds), initial=0.0))
        return float("inf") if fastest == 0.0 else 2.0 * sampling_margin / fastest

    def first_collision(self, positions_at: Callable[[np.ndarray], np.ndarray], period: float, count: int,
                        speeds: np.ndarray) -> tuple[float, tuple[str, str]] | None:
        """The first instant of a periodic path where a pair may come closer than the clearance, and that pair;
        None when the whole path keeps it.

        Args:
            positions_at: Chain readings (N, n) at times (N,) [s].
            period: [s]; the path repeats after it.
            count: Samples of one period checked first (``period / count`` apart).
            speeds: (n,) bounds of each joint's speed along the path [rad/s, m/s].
        """
        rates = self.levers @ np.abs(speeds)
        step = period / count
        times = np.arange(count) * step
        positions = positions_at(times)
        bounds = self.capsules.pair_distances(positions)  # (N, P) lower bounds of the distances
        margins = self.clearance + 0.5 * step * rates
        near = bounds < margins
        if not near.any():
            return None
        robot = self.collision.robot
        configurations = robot.full_configuration(positions)
        convex = _Bounds(self.convex.evaluator())
        for k in np.nonzero(near.any(axis=1))[0]:
            pairs = np.nonzero(near[k])[0]
            bounds[k, pairs] = np.maximum(bounds[k, pairs], convex.at(configurations[k], pairs, margins[pairs]))
        unproven = bounds + np.roll(bounds, -1, axis=0) < 2 * self.clearance + step * rates  # interval k, k + 1
        meshes = None
        for k, pair in zip(*np.nonzero(unproven)):
            start, end = times[k], times[k] + step
            ends = (bounds[k, pair], bounds[(k + 1) % count, pair])
            if self._by_convex(convex, positions_at, start, end, ends, int(pair), rates[pair], 1):
                continue
            meshes = meshes or _Meshes(self.collision.robot, self.collision.geometry)
            if not self._by_meshes(meshes, positions_at, start, end, int(pair), rates[pair], 1):
                return float(start), self.pair_names[pair]
        return None

    def _by_convex(self, convex, positions_at, start, end, ends, pair, rate, depth) -> bool:
        """Whether the convex bounds prove the interval (halving it up to :data:`REFINEMENTS` times)."""
        if ends[0] + ends[1] >= 2 * self.clearance + (end - start) * rate:
            return True
        if min(ends) < self.clearance or depth > REFINEMENTS:
            return False
        middle = 0.5 * (start + end)
        needed = self.clearance + 0.25 * (end - start) * rate
        configuration = self.collision.robot.full_configuration(positions_at(np.array([middle])))[0]
        there = float(convex.at(configuration, np.array([pair]), np.array([needed]))[0])
        return (self._by_convex(convex, positions_at, start, middle, (ends[0], there), pair, rate, depth + 1)
                and self._by_convex(convex, positions_at, middle, end, (there, ends[1]), pair, rate, depth + 1))

    def _by_meshes(self, meshes, positions_at, start, end, pair, rate, depth) -> bool:
        """Whether the meshes keep the interval's margin at both ends (halving it likewise)."""
        q = self.collision.robot.full_configuration(positions_at(np.array([start, end])))
        margin = self.clearance + 0.5 * (end - start) * rate
        if meshes.free(q[0], pair, margin) and meshes.free(q[1], pair, margin):
            return True
        if not (meshes.free(q[0], pair, self.clearance) and meshes.free(q[1], pair, self.clearance)):
            return False
        middle = 0.5 * (start + end)
        return depth <= REFINEMENTS and (self._by_meshes(meshes, positions_at, start, middle, pair, rate, depth + 1)
                                         and self._by_meshes(meshes, positions_at, middle, end, pair, rate, depth + 1))


class _Bounds:
    """Lower bounds of pairs' distances at readings: the hulls', and the pieces' where the hulls' fall short."""

    def __init__(self, evaluator) -> None:
        self.evaluator = evaluator

    def at(self, configuration: np.ndarray, pairs: np.ndarray, needed: np.ndarray) -> np.ndarray:
        """(len(pairs),) at a configuration of the full model; the pieces only where the hulls' is below
        ``needed`` (len(pairs),) [m]."""
        out = self.evaluator.hulls(configuration, pairs)
        short = out < needed
        if short.any():
            out[short] = np.maximum(out[short], self.evaluator.pieces(configuration, pairs[short]))
        return out


class _Meshes:
    """coal's collision check of one pair of meshes with a security margin (data of its own: nothing shared)."""

    def __init__(self, robot: Robot, geometry: pin.GeometryModel) -> None:
        self.robot, self.geometry = robot, geometry
        self.data, self.geometry_data = robot.model.createData(), geometry.createData()

    def free(self, configuration: np.ndarray, pair: int, margin: float) -> bool:
        """Whether ``pair`` is farther apart than ``margin`` [m] at a configuration of the full model."""
        self.geometry_data.collisionRequests[pair].security_margin = float(margin)
        pin.updateGeometryPlacements(self.robot.model, self.data, self.geometry, self.geometry_data, configuration)
        return not pin.computeCollision(self.geometry, self.geometry_data, pair)


def point_levers(robot: Robot, joint: int, reach: float) -> np.ndarray:
    """(n,) per chain joint, the largest distance [m] from its axis to the points within ``reach`` [m] of the
    origin of joint ``joint`` (of the full model ``robot.model``), whatever the configuration: the speed of
    those points per unit joint speed. 1 for a prismatic chain joint; 0 for the joints they do not hang from."""
    model = robot.model
    chain = {model.getJointId(j.name): k for k, j in enumerate(robot.chain)}
    travel = {model.getJointId(j.name): max(abs(j.lower), abs(j.upper)) for j in robot.chain if j.prismatic}
    out = np.zeros(robot.n_joints)
    while joint > 0:
        if joint in chain:
            out[chain[joint]] = 1.0 if joint in travel else max(reach, 1e-12)
        # the lever of the joints above grows by this joint's offset (and a prismatic joint's longest travel)
        reach += float(np.linalg.norm(model.jointPlacements[joint].translation)) + travel.get(joint, 0.0)
        joint = model.parents[joint]
    return out


def _reach(item: pin.GeometryObject) -> float:
    """The largest distance from ``item``'s joint origin to a point of its geometry [m] (its bounding sphere)."""
    shape = item.geometry.clone()  # the bounding box is computed on a copy: the model is not touched
    shape.computeLocalAABB()
    centre = item.placement.rotation @ np.asarray(shape.aabb_center) + item.placement.translation
    return float(np.linalg.norm(centre) + shape.aabb_radius)
