"""Measurement models from a measurement table (what a CSV file holds)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from pincal.errors import DataError
from pincal.measurements.plane import PlaneContacts
from pincal.measurements.pose import PoseMeasurements
from pincal.measurements.position import PositionMeasurements


def model_from_table(table, sigma: float, lever: float = 0.1, payload: np.ndarray | None = None):
    """The measurement model(s) of a :class:`~pincal.io.measurements_csv.MeasurementTable`.

    Rows with orientation columns are pose rows (one measured frame); rows
    with a plane name and no coordinates are contacts of marker 1 with that
    plane; the other rows are marker positions.

    Args:
        table: The table read from a file.
        sigma: Noise of one position coordinate, or of a contact's distance to its plane [m].
        lever: Length [m] that weighs one radian of orientation error (pose rows).
        payload: (N,) payload mass of each row [kg] (the table's ``payload`` column), or None.

    Returns:
        One model, or a list of models (positions and contacts) for a table with a plane column.
    """
    if sigma <= 0 or not np.isfinite(sigma):
        raise DataError(f"the noise must be a positive number of metres, not {sigma}")
    if payload is not None and table.planes is not None:
        raise DataError(f"{table.source}: a payload per row is not read with plane contacts (give --payload MASS)")
    if table.orientations is not None:
        if table.planes is not None:
            raise DataError(f"{table.source}: pose rows and plane contacts cannot be mixed")
        return _pose_model(table, sigma, lever, payload)
    if table.planes is None:
        return PositionMeasurements(table.joint_positions, table.points, sigma, payload)
    return _table_models(table, sigma)


def _table_models(table, sigma: float) -> list:
    """Position rows and plane contacts of a calibration-table file."""
    located = np.any(np.isfinite(table.points[:, :, 0]), axis=1)
    contact = np.array([bool(p) for p in table.planes]) & ~located
    models = []
    if located.any():
        models.append(PositionMeasurements(table.joint_positions[located], table.points[located], sigma))
    if contact.any():
        planes = tuple(p for p, c in zip(table.planes, contact) if c)
        models.append(PlaneContacts(table.joint_positions[contact], planes, sigma))
    unused = ~(located | contact)
    if unused.any():
        line = int(table.lines[np.flatnonzero(unused)[0]])
        raise DataError(f"{table.source}, line {line}: a row needs marker coordinates or a plane name")
    return models


def _pose_model(table, sigma: float, lever: float, payload: np.ndarray | None = None) -> PoseMeasurements:
    if table.n_markers != 1:
        raise DataError(f"{table.source}: pose rows of {table.n_markers} measured frames are not supported yet (one)")
    quaternions, positions = table.orientations[:, 0], table.points[:, 0]
    incomplete = ~(np.all(np.isfinite(quaternions), axis=1) & np.all(np.isfinite(positions), axis=1))
    if incomplete.any():
        line = int(table.lines[np.flatnonzero(incomplete)[0]])
        raise DataError(f"{table.source}, line {line}: a pose row needs both position and orientation")
    rotations = np.array([pin.Quaternion(q[3], q[0], q[1], q[2]).normalized().toRotationMatrix() for q in quaternions])
    return PoseMeasurements(table.joint_positions, positions, rotations, sigma, lever, payload)
