"""What a robot's measurements can identify, before any data is taken."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from pincal.errors import PincalError
from pincal.identifiability import Identifiability, identify
from pincal.measurements import unmeasured
from pincal.parametrisation import parametrise
from pincal.robot import Robot


def generic_identifiability(
    robot: Robot, measure: str = "position", n_markers: int = 1, n_rows: int = 100, seed: int = 0
) -> Identifiability:
    """Identifiable parameters for well-spread random configurations.

    Marker points are generic (off every joint axis) and the base placement
    random, so only structural redundancies remain.

    Args:
        robot: The robot and its chain.
        measure: ``"position"`` (marker points) or ``"pose"`` (full poses).
        n_markers: Number of markers (position measurements).
        n_rows: Number of random configurations.
        seed: Seed of the random configurations.
    """
    if measure not in ("position", "pose"):
        raise PincalError(f"unknown measure '{measure}': use position or pose")
    if n_markers < 1:
        raise PincalError(f"--markers must be at least 1, not {n_markers}")
    if n_rows < 1:
        raise PincalError(f"--rows must be positive, not {n_rows}")
    rng = np.random.default_rng(seed)
    base = pin.SE3(pin.exp3(rng.uniform(-np.pi, np.pi, 3)), rng.uniform(-2.0, 2.0, 3))
    joint_positions = robot.random_joint_positions(n_rows, rng, margin=0.05)
    if measure == "pose":
        param = parametrise(robot, tool="pose")
        tool = pin.SE3(pin.exp3(rng.uniform(-np.pi, np.pi, 3)), rng.uniform(-0.1, 0.1, 3))
        phi = param.with_base_and_tool(param.nominal, base, tool)
    else:
        param = parametrise(robot, n_markers)
        phi = param.with_base_and_tool(param.nominal, base, rng.uniform(-0.1, 0.1, (n_markers, 3)))
    _, jacobian = unmeasured(measure, joint_positions, n_markers).linearize(param, phi)
    return identify(jacobian, param)


def identify_report(robot: Robot, measure: str, n_markers: int, n_rows: int, seed: int) -> dict:
    """The JSON answer of ``pincal identify``."""
    result = generic_identifiability(robot, measure, n_markers, n_rows, seed)
    return {
        "robot": robot.source,
        "tool_frame": robot.tool_frame,
        "measure": measure,
        "markers": n_markers,
        "identifiable_parameters": result.n_identifiable,
        "identifiable": list(result.identifiable_names),
        "not_identifiable": [
            {
                "name": u.name,
                "merges_with": list(u.merges_with),
                "why": f"merges with {', '.join(u.merges_with)}" if u.merges_with else "moves no measured point",
            }
            for u in result.unidentifiable
        ],
        "condition_number": result.condition_number,
    }
