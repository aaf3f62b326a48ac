"""Read measurement tables: one CSV row per robot configuration.

File contract
-------------
* UTF-8 (an optional BOM is accepted), comma separated, LF or CRLF line
  endings. The header is the first line; whitespace around cells is
  stripped; lines of only whitespace are skipped anywhere.
* One column per movable chain joint, named exactly as the joint: the joint
  reading in radians (revolute) or metres (prismatic). Every cell is required.
* Numbers are finite and of magnitude at most 1e6 (m or rad): larger ones
  are beyond any robot (and their squares would overflow in the fit).
* Marker positions in the measurement frame, in metres: ``x, y, z`` for one
  marker or ``x1, y1, z1, ..., xK, yK, zK`` for K markers. Three empty cells
  mean the marker was not seen in that row.
* Optional marker orientations in the measurement frame, numbered like the
  positions: a quaternion ``qx, qy, qz, qw`` or URDF roll-pitch-yaw
  ``phix, phiy, phiz`` in radians with ``R = Rz(phiz) Ry(phiy) Rx(phix)``.
  Both are returned as unit quaternions (x, y, z, w).
* Optional name columns, one name per row ('' where empty): ``plane`` (the
  plane touched), ``point`` (the fixed point visited), ``pair`` (the two
  rows a distance joins), ``session`` (the instrument or fixture placement),
  ``image`` (the image file a camera took at the row, relative to the CSV's folder).
* An optional ``distance`` column: a length per row in metres (empty where none).
* Without marker columns, a ``plane``, ``point`` or ``distance`` column
  must say what the rows measure.
* An optional ``payload`` column holds the payload mass of each row [kg]
  (for the compliance joint error model); every cell is then required.
* Every other column is ignored and its name returned.

Checking the header and the cells is :mod:`pincal.io.csv_checks`; writing
is :mod:`pincal.io.csv_write`. Every problem raises
:class:`~pincal.errors.DataError` (reading) or
:class:`~pincal.errors.OutputError` (writing) with a one-line message naming
the file, the 1-based file line and the column.
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
from collections.abc import Sequence

import numpy as np

from pincal.records import dataclass
from pincal.errors import DataError
from pincal.io.csv_checks import (MAX_MAGNITUDE, QUATERNION_NORM_TOLERANCE, QUATERNION_UNIT_ROUNDING, Layout, Row,
                                  layout, listed)
from pincal.io.guarded import read_bytes

# The writers come through __getattr__ (a reader need not import them).
__all__ = ["MeasurementTable", "measurements_bytes", "read_measurements", "write_measurements",  # noqa: F822
           "QUATERNION_NORM_TOLERANCE"]



def __getattr__(name: str):
    """The writers (:mod:`pincal.io.csv_write`), imported when first asked for: reading needs none of them."""
    if name in ("measurements_bytes", "write_measurements"):
        from pincal.io import csv_write

        return getattr(csv_write, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: Cells made of these only are numbers exactly when Python's float() reads them as one.
_PLAIN_CELLS = re.compile(r"[0-9.eE+-]*")
#: The data lines of a table of plain numbers hold only these (cells, commas, line ends).
_PLAIN_DATA = re.compile(r"[0-9.eE+,\r\n-]*")


@dataclass(frozen=True, eq=False)
class MeasurementTable:
    """Measurements read from one file; arrays are read-only.

    ``joint_positions`` is (N, n) in ``joint_names`` order, radians or metres.
    ``points`` is (N, K, 3) marker positions in the measurement frame, metres,
    NaN where the marker was not seen (K = 0 without marker columns).
    ``orientations`` is (N, K, 4) unit quaternions (x, y, z, w) of the markers
    in the measurement frame, NaN where absent, or None without orientation
    columns. ``planes``, ``fixed_points``, ``pairs``, ``sessions`` and ``images`` hold one
    name per row ('' where empty) from the ``plane``, ``point``, ``pair``, ``session`` and
    ``image`` columns, or are None without that column; ``distances`` (N,)
    the ``distance`` column [m] (NaN where empty) or None. ``lines`` is the
    1-based file line of each row, for later messages. ``payload`` is (N,)
    payload masses [kg], or None without a ``payload`` column.
    """

    source: str
    joint_names: tuple[str, ...]
    joint_positions: np.ndarray
    points: np.ndarray
    orientations: np.ndarray | None
    planes: tuple[str, ...] | None
    ignored_columns: tuple[str, ...]
    lines: np.ndarray
    fixed_points: tuple[str, ...] | None = None
    pairs: tuple[str, ...] | None = None
    sessions: tuple[str, ...] | None = None
    distances: np.ndarray | None = None
    angles: np.ndarray | None = None
    pixels: np.ndarray | None = None
    payload: np.ndarray | None = None
    images: tuple[str, ...] | None = None

    @property
    def n_rows(self) -> int:
        return int(self.points.shape[0])

    @property
    def n_markers(self) -> int:
        return int(self.points.shape[1])

    @property
    def rows_without_measurement(self) -> int:
        """Rows where no marker was seen and no plane, point or distance is given."""
        measured = ~np.isnan(self.points).all(axis=2).all(axis=1) if self.n_markers else np.zeros(self.n_rows, bool)
        for observed in (self.angles, self.pixels):
            if observed is not None:
                measured |= np.isfinite(observed[..., 0]).any(axis=1)
        for names in (self.planes, self.fixed_points):
            if names is not None:
                measured |= np.array([bool(p) for p in names], dtype=bool)
        if self.distances is not None:
            measured |= np.isfinite(self.distances)
        return int((~measured).sum())


def read_measurements(path: str | os.PathLike, joint_names: Sequence[str], rpy_unit: float = 1.0) -> MeasurementTable:
    """Read a measurement CSV for the chain ``joint_names`` (movable joints, in order).

    ``rpy_unit`` is the size in radians of one unit of the roll-pitch-yaw
    columns (``pi / 180`` for degrees); they become quaternions on reading.
    """
    joint_names = tuple(joint_names)
    if len(set(joint_names)) != len(joint_names):
        raise ValueError(f"joint_names has duplicates: {joint_names}")
    source = os.fsdecode(path)
    text = _read_text(path, source)
    plain = plain_text_table(text)
    if plain is not None:  # (a header over plain numbers: no records to build; the same table as they give)
        header = [cell.strip() for cell in plain[0]]
        columns = layout(header, f"{source}, line 1", joint_names)
        fast = _table_of_values(plain[1], data_lines(len(plain[1])), columns, source, joint_names)
        if fast is not None:
            return fast
    records = _records(text, source)
    if not records:
        raise DataError(f"{source}: empty file, no header and no data rows")
    header_line, header = records[0]
    header = [cell.strip() for cell in header]
    if len(records) == 1:
        raise DataError(f"{source}: header only, no data rows")
    columns = layout(header, f"{source}, line {header_line}", joint_names)
    return _parse(records[1:], header, columns, source, joint_names, rpy_unit)


def _read_text(path: str | os.PathLike, source: str) -> str:
    data = read_bytes(path, source, "measurement file")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise DataError(f"{source}: not UTF-8 text (undecodable byte at offset {e.start})") from None
    if "\0" in text:
        raise DataError(f"{source}: contains NUL bytes, not a text CSV file")
    return text


def plain_text_table(text: str) -> tuple[list[str], np.ndarray] | None:
    """The header's cells and the ``(N, width)`` data of a table of plain numbers, read without building records.

    The same as reading the records when the header is the first line and
    holds no quote, and every later line is a data row (no blank lines) of as
    many cells as the header, each of digits, points, signs and exponents that
    Python's ``float`` reads as a finite number. Anything else gives None: the
    caller then reads the records (:func:`_records`), and says what is wrong
    and where if anything is. The data rows are on lines 2 to N + 1
    (:func:`data_lines`).
    """
    ends = [i for i in (text.find("\n"), text.find("\r")) if i >= 0]
    if not ends:
        return None
    first, body = text[: min(ends)], text[min(ends):]
    if '"' in first or not first.strip() or len(first) > csv.field_size_limit() or not _PLAIN_DATA.fullmatch(body):
        return None
    lines = body.replace("\r\n", "\n").replace("\r", "\n").split("\n")[1:]  # (the first was the header's end)
    if lines and not lines[-1]:
        lines.pop()  # the last line's end
    header = first.split(",")
    commas = len(header) - 1
    if not lines or any(line.count(",") != commas for line in lines):  # (a blank line has none)
        return None
    cells = ",".join(lines)
    if ",," in cells or cells.startswith(",") or cells.endswith(","):  # empty cells (markers not seen): row by row
        return None
    try:
        values = np.array(list(map(float, cells.split(","))))
    except ValueError:  # a lone sign or point
        return None
    if not np.isfinite(values).all():
        return None
    return header, values.reshape(len(lines), len(header))


def data_lines(n_rows: int) -> np.ndarray:
    """The file lines of the data rows of a :func:`plain_text_table`."""
    return np.arange(2, n_rows + 2, dtype=np.int64)


def _records(text: str, source: str) -> list[tuple[int, list[str]]]:
    """Non-blank CSV records with the file line each starts on."""
    reader = csv.reader(io.StringIO(text, newline=""))
    records = []
    line = 1  # a quoted cell may span lines, so track where each record starts
    try:
        for cells in reader:
            # Only whitespace-only lines are blank: a row of empty cells is data
            # (a chain without joints and no marker seen writes one).
            if len(cells) > 1 or (cells and cells[0].strip()):
                records.append((line, cells))
            line = reader.line_num + 1
    except csv.Error as e:
        raise DataError(f"{source}, line {line}: {e}") from None
    return records


def _parse(
    records: list[tuple[int, list[str]]],
    header: list[str],
    columns: Layout,
    source: str,
    joint_names: tuple[str, ...],
    rpy_unit: float = 1.0,
) -> MeasurementTable:
    n_rows, n_markers = len(records), len(columns.markers)
    joints = np.empty((n_rows, len(columns.joints)))
    points = np.full((n_rows, n_markers, 3), np.nan)
    orientations = np.full((n_rows, n_markers, 4), np.nan) if columns.orientations else None
    names: dict[str, list[str]] = {name: [] for name in columns.names}
    distances = np.full(n_rows, np.nan) if columns.distance is not None else None
    observed = {what: np.full((n_rows, len(groups), 2), np.nan) if groups else None
                for what, groups in (("bearing", columns.bearings), ("image point", columns.pixels))}
    payload = np.empty(n_rows)
    for r, (line, cells) in enumerate(records):
        at = f"{source}, line {line}"
        if len(cells) != len(header):
            raise DataError(f"{at}: {len(cells)} cells, expected {len(header)} (one per header column)")
        row = Row([cell.strip() for cell in cells], header, at)
        joints[r] = [row.number(i) for i in columns.joints]
        for k, group in enumerate(columns.markers):
            xyz = row.group(group, f"marker {k + 1}")
            if xyz is not None:
                points[r, k] = xyz
        for k, kind, group in columns.orientations:
            values = row.group(group, f"orientation of marker {k + 1}")
            if values is None:
                continue
            if np.isnan(points[r, k, 0]):
                raise DataError(
                    f"{at}, columns {listed(header[i] for i in group)}: "
                    f"orientation of marker {k + 1} given but its position is empty"
                )
            orientations[r, k] = (_rpy_to_quaternion(*(rpy_unit * v for v in values)) if kind == "rpy"
                                  else row.unit_quaternion(values, group))
        for name, i in columns.names.items():
            names[name].append(row.cells[i])
        if distances is not None:
            distances[r] = row.optional_number(columns.distance)
        for (what, values), groups in zip(observed.items(), (columns.bearings, columns.pixels)):
            for k, group in enumerate(groups):
                pair = row.group(group, f"{what} {k + 1}")
                if pair is not None:
                    values[r, k] = pair
        if columns.payload is not None:
            payload[r] = row.number(columns.payload)
    named = {name: tuple(values) for name, values in names.items()}
    return MeasurementTable(
        source=source,
        joint_names=joint_names,
        joint_positions=_read_only(joints),
        points=_read_only(points),
        orientations=None if orientations is None else _read_only(orientations),
        planes=named.get("plane"),
        ignored_columns=columns.ignored,
        lines=_read_only(np.array([line for line, _ in records], dtype=np.int64)),
        fixed_points=named.get("point"),
        pairs=named.get("pair"),
        sessions=named.get("session"),
        distances=None if distances is None else _read_only(distances),
        angles=None if observed["bearing"] is None else _read_only(observed["bearing"]),
        pixels=None if observed["image point"] is None else _read_only(observed["image point"]),
        payload=None if columns.payload is None else _read_only(payload),
        images=named.get("image"),
    )


def _table_of_values(values: np.ndarray, lines: np.ndarray, columns: Layout, source: str,
                     joint_names) -> MeasurementTable | None:
    """The table from every cell's number at once (``values``, (N, width), finite; ``lines`` their file lines) when
    there are only joints, markers, quaternions and a payload.

    None otherwise: the row-by-row parse (:func:`_parse`) then reads the table, and says what is wrong and where
    if anything is.
    """
    if not _plain_layout(columns):
        return None
    markers = np.array(columns.markers, dtype=int).reshape(-1, 3)
    if np.abs(values[:, [*columns.joints, *markers.ravel()]]).max(initial=0.0) > MAX_MAGNITUDE:
        return None  # the row-by-row parse names the cell
    orientations = None
    if columns.orientations:
        orientations = np.full((len(values), len(columns.markers), 4), np.nan)
        for k, _, group in columns.orientations:
            quaternions = _unit_quaternions(values[:, list(group)])
            if quaternions is None:
                return None  # the row-by-row parse names the row
            orientations[:, k] = quaternions
    return MeasurementTable(
        source=source,
        joint_names=joint_names,
        joint_positions=_read_only(values[:, list(columns.joints)]),
        points=_read_only(values[:, markers]),
        orientations=None if orientations is None else _read_only(orientations),
        planes=None,
        ignored_columns=columns.ignored,
        lines=_read_only(lines),
        payload=None if columns.payload is None else _read_only(values[:, columns.payload].copy()),
    )


def _plain_layout(columns: Layout) -> bool:
    """Whether a table of these columns is read at once from its numbers: joints, markers, quaternions, a payload."""
    return not (any(kind != "quaternion" for _, kind, _ in columns.orientations) or columns.names
                or columns.distance is not None or columns.bearings or columns.pixels)


def _unit_quaternions(quaternions: np.ndarray) -> np.ndarray | None:
    """(N, 4) the rows as :meth:`Row.unit_quaternion` reads them (the same norm, ``math.hypot``), or None if one
    is not a unit quaternion within the tolerance."""
    norms = np.array([math.hypot(*q) for q in quaternions.tolist()])
    if np.any(np.abs(norms - 1.0) > QUATERNION_NORM_TOLERANCE):
        return None
    rescaled = np.abs(norms - 1.0) > QUATERNION_UNIT_ROUNDING
    quaternions = quaternions.copy()
    quaternions[rescaled] /= norms[rescaled, None]
    return quaternions


def _read_only(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False  # the table is frozen; so are its arrays
    return array


def _rpy_to_quaternion(roll: float, pitch: float, yaw: float) -> list[float]:
    """Quaternion (x, y, z, w), w >= 0, of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    q = [
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    ]
    return [-v for v in q] if q[3] < 0 else q
