"""Write measurement tables that :func:`pincal.io.measurements_csv.read_measurements` reads back exactly."""

from __future__ import annotations

import csv
import io
import math
import numbers
import os
from collections.abc import Mapping, Sequence

import numpy as np

from pincal.errors import DataError
from pincal.io.csv_checks import AXES, GROUP_COLUMN, MAX_MAGNITUDE, QUATERNION_NORM_TOLERANCE
from pincal.io.files import write_atomically

__all__ = ["measurements_bytes", "write_measurements"]


def write_measurements(
    path: str | os.PathLike,
    joint_names: Sequence[str],
    joint_positions: np.ndarray,
    points: np.ndarray,
    orientations: np.ndarray | None = None,
    extra_columns: Mapping[str, Sequence] | None = None,
) -> None:
    """Write a table that :func:`read_measurements` reads back exactly.

    ``joint_positions`` (N, n) in radians / metres, ``points`` (N, K, 3) in
    metres in the measurement frame (NaN: marker not seen; K may be 0 when
    ``extra_columns`` say what the rows measure), ``orientations``
    (N, K, 4) unit quaternions (x, y, z, w) or NaN. ``extra_columns`` maps a
    column name (e.g. ``plane``) to N values: strings are written as they
    are, numbers with full precision, None and NaN as empty cells.

    The file is replaced atomically; bad arrays raise ValueError, an
    unwritable destination raises OutputError.
    """
    write_atomically(path, measurements_bytes(joint_names, joint_positions, points, orientations, extra_columns))


def measurements_bytes(
    joint_names: Sequence[str],
    joint_positions: np.ndarray,
    points: np.ndarray,
    orientations: np.ndarray | None = None,
    extra_columns: Mapping[str, Sequence] | None = None,
    observations: Mapping[str, np.ndarray] | None = None,
) -> bytes:
    """The file :func:`write_measurements` writes, as UTF-8 bytes (for a run's :class:`~pincal.io.outputs.Outputs`).

    ``observations`` maps ``"bearing"`` to (N, K, 2) angles (hz, zenith) [rad] or ``"pixel"`` to (N, J, 2)
    image points (u, v) [px], NaN where not observed; ``points`` is then (N, 0, 3).
    """
    text = _format_table(tuple(joint_names), joint_positions, points, orientations, extra_columns or {},
                         observations or {})
    return text.encode("utf-8")


def _format_table(
    joint_names: tuple[str, ...],
    joint_positions: np.ndarray,
    points: np.ndarray,
    orientations: np.ndarray | None,
    extra_columns: Mapping[str, Sequence],
    observations: Mapping[str, np.ndarray] | None = None,
) -> str:
    p = np.asarray(points, dtype=float)
    if p.ndim != 3 or p.shape[2] != 3 or p.shape[0] == 0 or (p.shape[1] == 0 and not extra_columns
                                                               and not observations):
        raise ValueError(f"points must have shape (N, K, 3) with N, K >= 1 (K = 0 with extra columns), got {p.shape}")
    n_rows, n_markers = p.shape[:2]
    q = np.asarray(joint_positions, dtype=float)
    if q.shape != (n_rows, len(joint_names)):
        raise ValueError(f"joint_positions must have shape {(n_rows, len(joint_names))}, got {q.shape}")
    if not np.isfinite(q).all():
        raise ValueError("joint_positions must be finite")
    if np.abs(q).max(initial=0.0) > MAX_MAGNITUDE or np.nanmax(np.abs(p), initial=0.0) > MAX_MAGNITUDE:
        raise ValueError(f"joint readings and marker coordinates must be at most {MAX_MAGNITUDE:g} in magnitude")
    columns = [(name, [repr(float(v)) for v in q[:, j]]) for j, name in enumerate(joint_names)]
    columns += _marker_columns(p, "position")
    if orientations is not None:
        o = np.asarray(orientations, dtype=float)
        if o.shape != (n_rows, n_markers, 4):
            raise ValueError(f"orientations must have shape {(n_rows, n_markers, 4)}, got {o.shape}")
        given = ~np.isnan(o).all(axis=2)
        if (given & np.isnan(p).all(axis=2)).any():
            raise ValueError("orientations given for markers without a position")
        if (abs(np.linalg.norm(o[given], axis=1) - 1.0) > QUATERNION_NORM_TOLERANCE).any():
            raise ValueError("orientations must be unit quaternions")
        columns += _marker_columns(o, "quaternion")
    for kind, values in (observations or {}).items():
        values = np.asarray(values, dtype=float)
        if values.ndim != 3 or values.shape[0] != n_rows or values.shape[2] != 2:
            raise ValueError(f"{kind} observations must have shape (N, K, 2) with N = {n_rows}, got {values.shape}")
        if np.nanmax(np.abs(values), initial=0.0) > MAX_MAGNITUDE:
            raise ValueError(f"{kind} observations must be at most {MAX_MAGNITUDE:g} in magnitude")
        columns += _marker_columns(values, kind)
    measured = {name for name, _ in columns[len(joint_names):]}
    clash = sorted(set(joint_names) & measured)
    if clash:  # the reader gives such a column to the joint: the file would not read back
        raise DataError(f"chain joint {clash[0]!r} is named like the measurement column {clash[0]!r}: one CSV cannot "
                        "hold both; rename the joint in the URDF")
    for name, values in extra_columns.items():
        if GROUP_COLUMN.fullmatch(name):
            raise ValueError(f"extra column {name!r} is reserved for marker data")
        if len(values) != n_rows:
            raise ValueError(f"extra column {name!r} has {len(values)} values, expected {n_rows}")
        columns.append((name, [_format_cell(v) for v in values]))

    header = [name for name, _ in columns]
    if len(set(header)) != len(header) or any(not n or n != n.strip() for n in header):
        raise ValueError(f"column names must be unique, non-empty and unpadded: {header}")
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(zip(*(cells for _, cells in columns)))
    return out.getvalue()


def _marker_columns(values: np.ndarray, kind: str) -> list[tuple[str, list[str]]]:
    """Columns of one marker block, numbered only when there are several markers."""
    absent = np.isnan(values).all(axis=2)
    if not (np.isfinite(values).all(axis=2) | absent).all():
        r, k = np.argwhere(~(np.isfinite(values).all(axis=2) | absent))[0]
        raise ValueError(f"{kind} of row {r}, marker {k} must be all finite or all NaN: {values[r, k]}")
    n_markers = values.shape[1]
    columns = []
    for k in range(n_markers):
        suffix = str(k + 1) if n_markers > 1 else ""
        for a, axis in enumerate(AXES[kind]):
            cells = ["" if absent[r, k] else repr(float(v)) for r, v in enumerate(values[:, k, a])]
            columns.append((axis + suffix, cells))
    return columns


def _format_cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, str):
        return value
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        return str(int(value))
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return "" if math.isnan(value) else repr(float(value))
    return str(value)
