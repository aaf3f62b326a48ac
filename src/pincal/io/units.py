"""Units of a measurement file: metres and radians, or millimetres and degrees when the user says so.

Data in the wrong units is valid in form and wrong in substance: millimetre
coordinates read as metres make a robot a thousand times too large, and the
fit then moves joint lengths by hundreds of metres. What looks like the wrong
unit is refused (:func:`unit_problems`), unless the user states the unit
(:class:`Units` converts) or forces the file to be read as it is.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Protocol

import numpy as np

from pincal.records import dataclass


class Chain(Protocol):
    """What the units need of a robot: its chain joints' names and kinds (a :class:`pincal.model.robot.Robot`)."""

    @property
    def chain(self) -> Sequence: ...

#: Marker coordinates whose median magnitude exceeds this [m] look like millimetres.
MILLIMETRE_HINT = 20.0
#: Revolute readings beyond this [rad] look like degrees.
DEGREE_HINT = 2.0 * np.pi + 0.5
#: One arc second [rad].
ARCSEC = np.pi / (180.0 * 3600.0)
_SCALES = {"m": 1.0, "mm": 1e-3, "rad": 1.0, "deg": np.pi / 180.0}


@dataclass(frozen=True)
class Units:
    """The units a file is written in.

    Attributes:
        length: ``"m"`` or ``"mm"``: marker coordinates, distances and prismatic joint readings.
        angle: ``"rad"`` or ``"deg"``: revolute joint readings and roll-pitch-yaw columns.
    """

    length: str = "m"
    angle: str = "rad"

    @property
    def angle_scale(self) -> float:
        """Radians per unit of the file's angles."""
        return _SCALES[self.angle]

    def to_si(self, robot: Chain, table):
        """The table in metres and radians (the same table when it already is)."""
        length, angle = _SCALES[self.length], _SCALES[self.angle]
        if length == 1.0 and angle == 1.0:
            return table
        scales = np.array([length if j.prismatic else angle for j in robot.chain])
        joints, points = table.joint_positions * scales, table.points * length
        joints.flags.writeable = points.flags.writeable = False
        distances = None if table.distances is None else table.distances * length
        if distances is not None:
            distances.flags.writeable = False
        angles = None if table.angles is None else table.angles * angle
        if angles is not None:
            angles.flags.writeable = False
        return replace(table, joint_positions=joints, points=points, distances=distances, angles=angles)


def degree_bound(lower: float, upper: float) -> float:
    """Largest revolute reading [rad] taken as radians: one turn and a half radian, or half a radian beyond
    limits of several turns (a continuous joint's infinite limits count as one turn)."""
    widest = max(abs(lower), abs(upper))
    return DEGREE_HINT if not np.isfinite(widest) else max(DEGREE_HINT, widest + 0.5)


def unit_problems(robot: Chain, table) -> list[str]:
    """What in ``table`` looks like millimetres or degrees, each with its evidence."""
    out = []
    coordinates = np.abs(table.points[np.isfinite(table.points)])
    if coordinates.size and _median(coordinates) > MILLIMETRE_HINT:
        out.append(f"{table.source}: marker coordinates look like millimetres (median |value| "
                   f"{_median(coordinates):.0f}, a robot's workspace is a few metres): give --units mm to convert")
    distances = np.abs(table.distances[np.isfinite(table.distances)]) if table.distances is not None else np.zeros(0)
    if distances.size and _median(distances) > MILLIMETRE_HINT:
        out.append(f"{table.source}, column 'distance': lengths look like millimetres (median {_median(distances):.0f}): "
                   "give --units mm to convert")
    for k, joint in enumerate(robot.chain):
        readings = np.abs(table.joint_positions[:, k])
        if not joint.prismatic and readings.max() > degree_bound(joint.lower, joint.upper):
            line = int(table.lines[int(np.argmax(readings))])
            out.append(f"{table.source}, line {line}, column '{joint.name}': reading {readings.max():.1f} looks "
                       "like degrees (beyond any turn of the joint): give --angles deg to convert")
    return out


def _median(values: np.ndarray) -> float:
    """Median of the values (``np.median`` imports numpy.ma, a tenth of the command's start-up)."""
    flat = np.sort(values.reshape(-1))
    middle = flat.size // 2
    return float(flat[middle] if flat.size % 2 else 0.5 * (flat[middle - 1] + flat[middle]))
