"""Measurement models: each gives its residual and its Jacobian (the surface of :class:`MeasurementModel`)."""

from __future__ import annotations

from pincal.measurements.ball_bar import BallBar
from pincal.measurements.distance import DistanceMeasurements
from pincal.measurements.fixed_point import FixedPoints
from pincal.measurements.model import MeasurementModel
from pincal.measurements.plane import PlaneContacts
from pincal.measurements.point_distance import PointDistance
from pincal.measurements.pose import PoseMeasurements
from pincal.measurements.position import PositionMeasurements
from pincal.measurements.scalar import unmeasured_points


def unmeasured(
    measure: str, joint_positions, n_markers: int = 1, lever: float = 0.1
) -> PositionMeasurements | PoseMeasurements:
    """A model of ``measure`` (``"position"`` or ``"pose"``) at these configurations with zero
    measurements and unit noise: its Jacobian is the design's, its residual minus the prediction.
    ``lever`` [m per rad] weighs the orientation of poses."""
    import numpy as np

    if measure == "pose":
        n = len(joint_positions)
        return PoseMeasurements(joint_positions, np.zeros((n, 3)), np.tile(np.eye(3), (n, 1, 1)), 1.0, lever)
    return unmeasured_points(joint_positions, n_markers)

__all__ = ["BallBar", "DistanceMeasurements", "FixedPoints", "MeasurementModel", "PlaneContacts", "PointDistance",
           "PoseMeasurements", "PositionMeasurements", "unmeasured"]
