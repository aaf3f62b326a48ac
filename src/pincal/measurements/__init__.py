"""Measurement models: each gives its residual and its Jacobian."""

from __future__ import annotations

from typing import Union

from pincal.measurements.distance import DistanceMeasurements
from pincal.measurements.plane import PlaneContacts
from pincal.measurements.pose import PoseMeasurements
from pincal.measurements.position import PositionMeasurements

#: What :func:`pincal.calibrate` accepts.
MeasurementModel = Union[PositionMeasurements, PoseMeasurements, PlaneContacts, DistanceMeasurements]

__all__ = ["DistanceMeasurements", "MeasurementModel", "PlaneContacts", "PoseMeasurements", "PositionMeasurements"]
