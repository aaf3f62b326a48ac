"""Warnings for suspicious measurement data, each with its evidence (not errors: the data may be right).

Units that look wrong are not warnings but refusals: see :mod:`pincal.io.units`.
"""

from __future__ import annotations

import numpy as np

from pincal.robot import Robot


def data_warnings(robot: Robot, table) -> list[str]:
    """What looks wrong in a measurement table but may be right: readings outside the joint limits."""
    out = []
    for k, joint in enumerate(robot.chain):
        readings = table.joint_positions[:, k]
        outside = (readings < joint.lower - 1e-9) | (readings > joint.upper + 1e-9)
        if outside.any():
            lines = ", ".join(str(int(line)) for line in table.lines[outside][:5])
            out.append(f"{table.source}, column '{joint.name}': {int(outside.sum())} rows outside the joint limits "
                       f"[{joint.lower:g}, {joint.upper:g}] (lines {lines}{' ...' if outside.sum() > 5 else ''})")
    return out
