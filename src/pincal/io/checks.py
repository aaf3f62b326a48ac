"""Warnings for suspicious measurement data, each with its evidence (not errors: the data may be right)."""

from __future__ import annotations

import numpy as np

from pincal.robot import Robot

#: Marker coordinates whose median magnitude exceeds this [m] look like millimetres.
MILLIMETRE_HINT = 20.0
#: Revolute readings beyond this [rad] look like degrees.
DEGREE_HINT = 2.0 * np.pi + 0.5


def data_warnings(robot: Robot, table) -> list[str]:
    """What looks wrong in a measurement table: units, joint limits."""
    out = []
    where = table.source
    coordinates = table.points[np.isfinite(table.points)]
    if coordinates.size and _median(np.abs(coordinates)) > MILLIMETRE_HINT:
        out.append(f"{where}: marker coordinates look like millimetres (median |value| "
                   f"{_median(np.abs(coordinates)):.0f}); the format wants metres")
    for k, joint in enumerate(robot.chain):
        readings = table.joint_positions[:, k]
        if not joint.prismatic and np.max(np.abs(readings)) > DEGREE_HINT:
            out.append(f"{where}, column '{joint.name}': readings up to {np.max(np.abs(readings)):.1f} look like "
                       "degrees; the format wants radians")
        outside = (readings < joint.lower - 1e-9) | (readings > joint.upper + 1e-9)
        if outside.any():
            lines = ", ".join(str(int(line)) for line in table.lines[outside][:5])
            out.append(f"{where}, column '{joint.name}': {int(outside.sum())} rows outside the joint limits "
                       f"[{joint.lower:g}, {joint.upper:g}] (lines {lines}{' ...' if outside.sum() > 5 else ''})")
    return out


def _median(values: np.ndarray) -> float:
    """Median of the values (``np.median`` imports numpy.ma, a tenth of the command's start-up)."""
    flat = np.sort(values.reshape(-1))
    middle = flat.size // 2
    return float(flat[middle] if flat.size % 2 else 0.5 * (flat[middle - 1] + flat[middle]))
