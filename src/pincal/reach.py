"""Configurations that put the tool point at a given place (inverse kinematics on Pinocchio).

Damped least-squares steps on the joint readings, ``dq = J^T (J J^T + l I)^-1 e``
with ``J`` the tool point's Jacobian (Pinocchio's frame Jacobian, point
lever added), from a start inside the joint limits; steps are clipped to
the limits. Different starts give different configurations reaching the
same place: a ball in a socket seen from many sides.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from pincal.robot import Robot

#: Distance to the target [m] below which a configuration reaches it.
REACHED = 1e-10


def reach(
    robot: Robot,
    model: pin.Model,
    tool_point: np.ndarray,
    target: np.ndarray,
    start: np.ndarray,
    iterations: int = 60,
) -> np.ndarray | None:
    """Readings (chain order) that put ``tool_point`` (tool frame) at ``target`` (URDF root frame), or None.

    Args:
        robot: The robot (its chain, limits and tool frame).
        model: A chain model of it (nominal, or a simulated truth's).
        tool_point: (3,) the point in the tool frame [m].
        target: (3,) where it must be, in the URDF root frame [m].
        start: (n,) readings to start from, inside the limits.
        iterations: Step cap.
    """
    lower = np.array([j.lower for j in robot.chain])
    upper = np.array([j.upper for j in robot.chain])
    data = model.createData()
    q = np.clip(np.asarray(start, float).copy(), lower, upper)
    damping = 1e-6
    for _ in range(iterations):
        point, jacobian = tool_point_and_jacobian(robot, model, data, q, tool_point)
        error = target - point
        if np.linalg.norm(error) < REACHED:
            return q
        step = jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + damping * np.eye(3), error)
        q = np.clip(q + step, lower, upper)
    return None


def tool_point_and_jacobian(robot: Robot, model: pin.Model, data: pin.Data, q: np.ndarray, tool_point: np.ndarray):
    """The tool point in the URDF root frame [m] and its derivative (3, n) with respect to the readings."""
    configuration = robot.configuration(q[None])[0]
    frame = robot.tool_frame_id
    pin.computeJointJacobians(model, data, configuration)
    pin.updateFramePlacements(model, data)
    jacobian = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
    tool = data.oMf[frame]
    lever = tool.rotation @ tool_point
    # Readings map to Pinocchio's velocities one to one for revolute, continuous and prismatic joints.
    linear = jacobian[:3] + np.cross(jacobian[3:].T, lever).T
    return tool.translation + lever, linear
