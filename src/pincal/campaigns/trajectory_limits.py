"""What a planned exciting trajectory must keep to, and the check that it does, at every instant.

- **Positions, velocities, accelerations**: :class:`pincal.dynamics.trajectory.JointLimits` (the URDF's
  position limits less a margin; velocities and accelerations from the URDF or the options). Fourier
  trajectories are scaled into them with bounds that hold between samples too
  (:func:`pincal.dynamics.trajectory.fitted_trajectory`), and checked again here.
- **Torques**: the URDF's ``effort`` per joint, against the nominal model's inverse dynamics (RNEA, the
  URDF's inertials and a known payload) at the dense samples below.
- **Workspace**: the chain joints' origins and the tool frame's origin stay above ``--floor`` and inside
  ``--box`` (points, not the links' surfaces): at every sample by at least what the point can move in half a
  step (its speed bound from :func:`pincal.model.path_collision.point_levers`), so between samples too.
- **Self-collision**: :class:`pincal.model.path_collision.PathCollision` (every checked pair keeps a
  clearance at every instant).

The dense samples cover one period (the trajectory repeats exactly), spaced so that no margin exceeds the
clearance by more than :data:`pincal.model.path_collision.SAMPLING_MARGIN`, and at most 10 ms apart.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.campaigns.planning import Workspace
from pincal.dynamics.bodies import inertia_from_parameters
from pincal.dynamics.recording import Payload
from pincal.dynamics.trajectory import FourierTrajectory, JointLimits
from pincal.model.capsules import joint_frames
from pincal.model.path_collision import SAMPLING_MARGIN, PathCollision, point_levers
from pincal.model.robot import Robot

#: Largest spacing of the dense samples [s].
LONGEST_STEP = 0.01
#: Efforts above this [N m, N], or none, are no limit (URDFs write 1e9 or nothing where there is none).
NO_EFFORT = 1e5


@dataclass(frozen=True)
class Violation:
    """The first limit a trajectory breaks: its kind (``position``, ``velocity``, ``acceleration``, ``torque``,
    ``floor``, ``box``, ``self-collision``), a sentence saying where, and by how much (the excess as a share of
    the limit; 0 for a collision)."""

    limit: str
    text: str
    excess: float = 0.0


@dataclass(frozen=True, eq=False)
class TrajectoryLimits:
    """Every limit of a planned trajectory, and its checks.

    Attributes:
        robot: The chain.
        joints: Position, velocity and acceleration limits per joint.
        effort: (n,) the URDF's effort limits [N m, N] (inf where it gives none).
        payload: A known payload carried on the tool frame, or None.
        workspace: ``--floor`` and ``--box`` (the cone of view is for measurements, not motions).
        collision: The path check, or None (``--no-collision-check``).
    """

    robot: Robot
    joints: JointLimits
    effort: np.ndarray
    payload: Payload | None
    workspace: Workspace
    collision: PathCollision | None

    def __post_init__(self) -> None:
        model = pin.Model(self.robot.chain_model)
        if self.payload is not None:
            last = self.robot.chain[-1].index
            model.inertias[last] = model.inertias[last] + self.robot.tool_in_last_joint.act(
                inertia_from_parameters(self.payload.parameters))
        object.__setattr__(self, "_model", model)
        object.__setattr__(self, "_data", model.createData())
        full = self.robot.model
        frames = [full.getJointId(j.name) for j in self.robot.chain]
        points = [point_levers(self.robot, frame, 0.0) for frame in frames]
        tool = full.frames[full.getFrameId(self.robot.tool_frame)]
        points.append(point_levers(self.robot, tool.parentJoint, float(np.linalg.norm(tool.placement.translation))))
        object.__setattr__(self, "_point_levers", np.array(points))

    @property
    def limited_torque(self) -> np.ndarray:
        return np.isfinite(self.effort)

    def torques(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """(N, n) the nominal model's joint torques [N m, N] (RNEA, the payload included)."""
        model, data = self._model, self._data
        return np.array([pin.rnea(model, data, c, v, a) for c, v, a in zip(self.robot.configuration(q), qd, qdd)])

    def points(self, q: np.ndarray) -> np.ndarray:
        """(N, n + 1, 3) the chain joints' origins and the tool frame's origin in the root frame [m]."""
        rotations, origins = joint_frames(self.robot, q)
        full = self.robot.model
        tool = full.frames[full.getFrameId(self.robot.tool_frame)]
        ids = [full.getJointId(j.name) for j in self.robot.chain]
        tip = origins[:, tool.parentJoint] + rotations[:, tool.parentJoint] @ tool.placement.translation
        return np.concatenate([origins[:, ids], tip[:, None, :]], axis=1)

    def workspace_excess(self, points: np.ndarray, margins: np.ndarray | float = 0.0) -> np.ndarray:
        """(N, n + 1) how far [m] each point is below the floor or outside the box (each shrunk by ``margins``
        per point); 0 inside."""
        return _excess(self.workspace, points, margins)

    def dense_times(self, trajectory: FourierTrajectory) -> tuple[np.ndarray, float, np.ndarray]:
        """The dense samples of one period [s], their spacing [s], and the joint speed bounds (n,) they assume."""
        _, _, speeds, _ = trajectory.extremes()
        spacing = LONGEST_STEP
        if self.collision is not None:
            spacing = min(spacing, self.collision.spacing(speeds))
        if self.workspace.floor is not None or self.workspace.box_min is not None:
            fastest = float(np.max(self._point_levers @ speeds))
            spacing = min(spacing, 2.0 * SAMPLING_MARGIN / fastest if fastest > 0 else spacing)
        count = max(2, int(math.ceil(trajectory.period / spacing)))
        return np.arange(count) * (trajectory.period / count), trajectory.period / count, speeds

    def violation(self, trajectory: FourierTrajectory) -> Violation | None:
        """The first limit ``trajectory`` breaks at some instant, or None (cheap checks first)."""
        names = self.robot.joint_names
        low, high, speed, acceleration = trajectory.extremes()
        tolerance = 1e-9
        for k, name in enumerate(names):
            if low[k] < self.joints.lower[k] - tolerance or high[k] > self.joints.upper[k] + tolerance:
                return Violation("position", f"{name} leaves [{self.joints.lower[k]:.4g}, {self.joints.upper[k]:.4g}]")
            for kind, value, limit in (("velocity", speed[k], self.joints.velocity[k]),
                                       ("acceleration", acceleration[k], self.joints.acceleration[k])):
                if value > limit * (1 + tolerance):
                    return Violation(kind, f"{name} reaches {value:.4g}, above {limit:.4g}", value / limit - 1)
        times, spacing, speeds = self.dense_times(trajectory)
        q, qd, qdd = trajectory.at(times)
        if self.limited_torque.any():
            ratio = np.abs(self.torques(q, qd, qdd)) / self.effort
            worst = np.unravel_index(np.argmax(ratio), ratio.shape)
            if ratio[worst] > 1.0:
                unit = "N" if self.robot.chain[worst[1]].prismatic else "N m"
                return Violation("torque", f"{names[worst[1]]} needs {ratio[worst] * self.effort[worst[1]]:.4g} "
                                 f"{unit} at t = {times[worst[0]]:.3f} s, above its effort limit "
                                 f"{self.effort[worst[1]]:.4g} {unit}", float(ratio[worst] - 1.0))
        if self.workspace.floor is not None or self.workspace.box_min is not None:
            margins = 0.5 * spacing * (self._point_levers @ speeds)
            points = self.points(q)
            for kind, space in (("floor", Workspace(floor=self.workspace.floor)),
                                ("box", Workspace(box_min=self.workspace.box_min, box_max=self.workspace.box_max))):
                excess = _excess(space, points, margins)
                worst = np.unravel_index(np.argmax(excess), excess.shape)
                if excess[worst] > 0.0:
                    where = "the tool frame" if worst[1] == len(names) else f"{names[worst[1]]}'s origin"
                    return Violation(kind, f"{where} at t = {times[worst[0]]:.3f} s is {excess[worst]:.3g} m "
                                     f"{'below the --floor' if kind == 'floor' else 'outside the --box'} (with its "
                                     "sampling margin)", float(excess[worst]))
        if self.collision is not None:
            hit = self.collision.first_collision(lambda t: trajectory.at(t)[0], trajectory.period, len(times),
                                                 speeds)
            if hit is not None:
                return Violation("self-collision", f"{hit[1][0]} and {hit[1][1]} may come within "
                                 f"{self.collision.clearance * 1e3:.3g} mm of each other near t = {hit[0]:.3f} s")
        return None


def _excess(space: Workspace, points: np.ndarray, margins) -> np.ndarray:
    excess = np.zeros(points.shape[:2])
    margins = np.broadcast_to(margins, points.shape[1])[None, :]
    if space.floor is not None:
        excess = np.maximum(excess, space.floor + margins - points[:, :, 2])
    if space.box_min is not None:
        below = np.max(space.box_min + margins[:, :, None] - points, axis=2)
        above = np.max(points - space.box_max + margins[:, :, None], axis=2)
        excess = np.maximum(excess, np.maximum(below, above))
    return excess


def effort_limits(robot: Robot) -> np.ndarray:
    """(n,) the URDF's effort limit per chain joint [N m, N]; inf where it gives none."""
    model = robot.chain_model
    limits = np.array([float(model.effortLimit[model.idx_vs[j.index]]) for j in robot.chain])
    return np.where((limits > 0) & np.isfinite(limits) & (limits < NO_EFFORT), limits, np.inf)
