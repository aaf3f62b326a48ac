"""Measurement models: each gives its residual and its Jacobian."""

from pincal.measurements.position import PositionMeasurements

__all__ = ["PositionMeasurements"]
