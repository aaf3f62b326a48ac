"""Measurement models: each gives its residual and its Jacobian."""

from pincal.measurements.pose import PoseMeasurements
from pincal.measurements.position import PositionMeasurements

__all__ = ["PoseMeasurements", "PositionMeasurements"]
