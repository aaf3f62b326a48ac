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

from pincal.model.robot import Robot

#: Distance to the target [m] below which a configuration reaches it.
REACHED = 1e-10
#: Largest change of one reading per step [rad] / [m].
MAX_STEP = 0.3


def reach(
    robot: Robot,
    model: pin.Model,
    tool_point: np.ndarray,
    target: np.ndarray,
    start: np.ndarray,
    iterations: int = 40,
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
    for iteration in range(iterations):
        point, jacobian = tool_point_and_jacobian(robot, model, data, q, tool_point)
        error = target - point
        distance = np.linalg.norm(error)
        if distance < REACHED:
            return q
        if iteration >= iterations // 2 and distance > 1e-3:  # stuck against a limit or a singularity: give up
            return None
        step = jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + damping * np.eye(3), error)
        step *= min(1.0, MAX_STEP / np.max(np.abs(step)))  # large steps overshoot into the limits
        q = np.clip(q + step, lower, upper)
    return None


def tool_point_and_jacobian(robot: Robot, model: pin.Model, data: pin.Data, q: np.ndarray, tool_point: np.ndarray):
    """The tool point in the URDF root frame [m] and its derivative (3, n) with respect to the readings."""
    configuration = robot.configuration(q[None])[0] if any(j.continuous for j in robot.chain) else q
    frame = robot.tool_frame_id
    jacobian = pin.computeFrameJacobian(model, data, configuration, frame, pin.LOCAL_WORLD_ALIGNED)
    tool = data.oMf[frame]  # computeFrameJacobian placed the frame
    x, y, z = tool.rotation @ tool_point
    # Readings map to Pinocchio's velocities one to one for revolute, continuous and prismatic joints:
    # the point's velocity is v + w x lever, i.e. v - [lever]x w.
    linear = jacobian[:3] - np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]]) @ jacobian[3:]
    return tool.translation + (x, y, z), linear
