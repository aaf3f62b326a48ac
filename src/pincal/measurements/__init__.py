"""Measurement models: each gives its residual and its Jacobian (the surface of :class:`MeasurementModel`).

Each kind is imported when it is first named (``pincal.measurements.BallBar``):
a command reads one or two kinds, and importing all of them would cost it
more than its fit of a small data set.
"""

from __future__ import annotations

import importlib
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from pincal.measurements.pose import PoseMeasurements
    from pincal.measurements.position import PositionMeasurements

_KINDS = {
    "BallBar": "ball_bar",
    "Bearings": "bearing",
    "DistanceMeasurements": "distance",
    "FixedPoints": "fixed_point",
    "ImagePoints": "image",
    "MarkerDistance": "marker_distance",
    "MeasurementModel": "model",
    "PlaneContacts": "plane",
    "PointDistance": "point_distance",
    "PoseMeasurements": "pose",
    "PositionMeasurements": "position",
    "unmeasured_points": "scalar",
}


def __getattr__(name: str):
    module = _KINDS.get(name)
    if module is None:
        raise AttributeError(f"module 'pincal.measurements' has no attribute '{name}'")
    return getattr(importlib.import_module(f"pincal.measurements.{module}"), name)


def is_kind(model, name: str) -> bool:
    """``isinstance(model, NAME)`` for a kind named as in this package (``"Bearings"``), without importing its module.

    No model of a kind exists before its module is imported, so a report or a
    start that asks a file of marker positions whether it holds bearings hears
    no without loading the bearing models.
    """
    module = sys.modules.get(f"pincal.measurements.{_KINDS[name]}")
    return module is not None and isinstance(model, getattr(module, name))


def unmeasured(
    measure: str, joint_positions, n_markers: int = 1, lever: float = 0.1
) -> PositionMeasurements | PoseMeasurements:
    """A model of ``measure`` (``"position"`` or ``"pose"``) at these configurations with zero
    measurements and unit noise: its Jacobian is the design's, its residual minus the prediction.
    ``lever`` [m per rad] weighs the orientation of poses."""
    import numpy as np

    from pincal.measurements.pose import PoseMeasurements
    from pincal.measurements.scalar import unmeasured_points

    if measure == "pose":
        n = len(joint_positions)
        return PoseMeasurements(joint_positions, np.zeros((n, 3)), np.tile(np.eye(3), (n, 1, 1)), 1.0, lever)
    return unmeasured_points(joint_positions, n_markers)


__all__ = ["BallBar", "Bearings", "MarkerDistance", "DistanceMeasurements", "FixedPoints", "ImagePoints", "MeasurementModel",
           "PlaneContacts", "PointDistance", "PoseMeasurements", "PositionMeasurements", "is_kind", "unmeasured"]
