"""Self-collision checks of configurations, with Pinocchio's geometry model and coal.

Every pair of geometries is checked except those an SRDF disables (given,
or found next to the URDF: ``NAME.srdf`` beside it or in ``../srdf/``, or
example-robot-data's), geometries of one link or of adjacent links, and
pairs already touching at the neutral configuration (what an SRDF's
"adjacent" and "never" entries say; several shipped SRDFs leave them out).
Meshes named ``package://`` are found through example-robot-data's share
folder and the ``package_dirs`` given.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.errors import RobotError
from pincal.model.native_stderr import captured_stderr
from pincal.model.robot import Robot


@dataclass(frozen=True)
class SelfCollision:
    """A collision checker for a robot's configurations.

    Attributes:
        robot: The robot.
        geometry: Collision geometry with the pairs to check.
        pairs_from: Where the pairs came from (an SRDF path, or the heuristic).
    """

    robot: Robot
    geometry: pin.GeometryModel
    pairs_from: str

    def is_free(self, joint_positions: np.ndarray) -> np.ndarray:
        """(N,) True where the chain readings (N, n) put no checked pair in contact."""
        model = self.robot.model
        data, geometry_data = model.createData(), self.geometry.createData()
        configurations = self.robot.full_configuration(joint_positions)
        return np.array([not pin.computeCollisions(model, data, self.geometry, geometry_data, q, True)
                         for q in configurations])


def self_collision(robot: Robot, srdf: str | os.PathLike | None = None, package_dirs=()) -> SelfCollision:
    """The self-collision checker of ``robot``.

    Raises:
        RobotError: The collision meshes cannot be loaded, or the SRDF cannot be read.
    """
    # Meshes named by relative paths are found beside the URDF, as when Pinocchio reads the file itself.
    dirs = [*map(str, package_dirs), str(robot.urdf_path.resolve().parent), *_example_robot_data_dirs()]
    failure = None
    with captured_stderr() as printed:  # the URDF's bytes as read once, not the file again
        try:
            geometry = pin.buildGeomFromUrdfString(robot.model, robot.urdf.text, pin.GeometryType.COLLISION,
                                                   package_dirs=dirs)
        except Exception as exc:
            failure = exc
    if failure is not None:
        reason = printed.first_error() or " ".join(str(failure).split())
        raise RobotError(f"{robot.urdf_path.name}: cannot load its collision meshes ({reason}); "
                         "give the folder holding its packages (--package-dir), or allow self-colliding "
                         "configurations (--no-collision-check)")
    geometry.addAllCollisionPairs()
    srdf_path = Path(srdf) if srdf else _find_srdf(robot)
    if srdf_path is not None:
        with captured_stderr() as printed:
            try:
                pin.removeCollisionPairs(robot.model, geometry, str(srdf_path))
            except Exception as exc:
                failure = exc
        if failure is not None:
            reason = printed.first_error() or " ".join(str(failure).split())
            raise RobotError(f"{srdf_path}: cannot read the SRDF: {reason}")
    _remove_adjacent_and_touching(robot.model, geometry)
    source = f"SRDF {srdf_path}" if srdf_path else "no SRDF"
    return SelfCollision(robot, geometry, f"{source}; same or adjacent links and pairs touching at neutral left out")


def _example_robot_data_dirs() -> list[str]:
    try:
        import example_robot_data
    except ImportError:
        return []
    robots = Path(example_robot_data.getModelPath("ur_description/urdf/ur5_robot.urdf"))
    return [str(robots.parent.parent), str(robots)]


def _find_srdf(robot: Robot) -> Path | None:
    urdf = robot.urdf_path
    candidates = [urdf.with_suffix(".srdf"), urdf.parent.parent / "srdf" / f"{urdf.stem}.srdf"]
    try:
        from example_robot_data.robots_loader import ROBOTS

        loader = ROBOTS.get(robot.source)
        if loader is not None and getattr(loader, "srdf_filename", None):
            candidates.append(urdf.parents[len(Path(loader.urdf_subpath).parts)] / loader.srdf_subpath / loader.srdf_filename)
    except ImportError:
        pass
    return next((c for c in candidates if c.is_file()), None)


def _remove_adjacent_and_touching(model: pin.Model, geometry: pin.GeometryModel) -> None:
    data, geometry_data = model.createData(), geometry.createData()
    pin.computeCollisions(model, data, geometry, geometry_data, pin.neutral(model), False)
    keep = []
    for k, pair in enumerate(geometry.collisionPairs):
        a, b = (geometry.geometryObjects[i].parentJoint for i in (pair.first, pair.second))
        adjacent = a == b or model.parents[a] == b or model.parents[b] == a
        if not adjacent and not geometry_data.collisionResults[k].isCollision():
            keep.append(pair)
    geometry.removeAllCollisionPairs()
    for pair in keep:
        geometry.addCollisionPair(pair)
