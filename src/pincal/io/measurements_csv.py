"""Read and write measurement tables: one CSV row per robot configuration.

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
* An optional ``plane`` column holds a plane name per row.
* An optional ``payload`` column holds the payload mass of each row [kg]
  (for the compliance joint error model); every cell is then required.
* Every other column is ignored and its name returned.

Every problem raises :class:`~pincal.errors.DataError` (reading) or
:class:`~pincal.errors.OutputError` (writing) with a one-line message naming
the file, the 1-based file line and the column.
"""

from __future__ import annotations

import csv
import io
import math
import numbers
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from pincal.errors import DataError
from pincal.io.files import write_atomically
from pincal.options import MAX_MAGNITUDE

__all__ = ["MeasurementTable", "measurements_bytes", "read_measurements", "write_measurements"]

QUATERNION_NORM_TOLERANCE = 1e-3

_AXES = {
    "position": ("x", "y", "z"),
    "quaternion": ("qx", "qy", "qz", "qw"),
    "rpy": ("phix", "phiy", "phiz"),
}
_KIND_OF_AXIS = {axis: kind for kind, axes in _AXES.items() for axis in axes}
_GROUP_COLUMN = re.compile(r"(phi[xyz]|q[xyzw]|[xyz])(\d*)")
_MAX_MARKER = 999_999
# Stricter than float(): no 'nan', 'inf', '1_000', hex or non-ASCII digits.
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
#: Cells made of these only are numbers exactly when Python's float() reads them as one.
_PLAIN_CELLS = re.compile(r"[0-9.eE+-]*")


@dataclass(frozen=True, eq=False)
class MeasurementTable:
    """Measurements read from one file; arrays are read-only.

    ``joint_positions`` is (N, n) in ``joint_names`` order, radians or metres.
    ``points`` is (N, K, 3) marker positions in the measurement frame, metres,
    NaN where the marker was not seen. ``orientations`` is (N, K, 4) unit
    quaternions (x, y, z, w) of the markers in the measurement frame, NaN where
    absent, or None without orientation columns. ``planes`` holds one plane
    name per row ('' where empty) or is None without a ``plane`` column.
    ``lines`` is the 1-based file line of each row, for later messages.
    ``payload`` is (N,) payload masses [kg], or None without a ``payload`` column.
    """

    source: str
    joint_names: tuple[str, ...]
    joint_positions: np.ndarray
    points: np.ndarray
    orientations: np.ndarray | None
    planes: tuple[str, ...] | None
    ignored_columns: tuple[str, ...]
    lines: np.ndarray
    payload: np.ndarray | None = None

    @property
    def n_rows(self) -> int:
        return int(self.points.shape[0])

    @property
    def n_markers(self) -> int:
        return int(self.points.shape[1])

    @property
    def rows_without_measurement(self) -> int:
        """Rows where no marker was seen and no plane is named."""
        measured = ~np.isnan(self.points).all(axis=2).all(axis=1)
        if self.planes is not None:
            measured |= np.array([bool(p) for p in self.planes], dtype=bool)
        return int((~measured).sum())


# ----------------------------------------------------------------- reading


@dataclass(frozen=True)
class _Layout:
    """Which header column holds what (all indices are header positions)."""

    joints: tuple[int, ...]
    markers: tuple[tuple[int, ...], ...]  # x, y, z per marker
    orientations: tuple[tuple[int, str, tuple[int, ...]], ...]  # marker, kind, columns
    plane: int | None
    ignored: tuple[str, ...]
    payload: int | None = None


def read_measurements(path: str | os.PathLike, joint_names: Sequence[str], rpy_unit: float = 1.0) -> MeasurementTable:
    """Read a measurement CSV for the chain ``joint_names`` (movable joints, in order).

    ``rpy_unit`` is the size in radians of one unit of the roll-pitch-yaw
    columns (``pi / 180`` for degrees); they become quaternions on reading.
    """
    joint_names = tuple(joint_names)
    if len(set(joint_names)) != len(joint_names):
        raise ValueError(f"joint_names has duplicates: {joint_names}")
    source = os.fsdecode(path)
    records = _records(_read_text(path, source), source)
    if not records:
        raise DataError(f"{source}: empty file, no header and no data rows")
    header_line, header = records[0]
    header = [cell.strip() for cell in header]
    if len(records) == 1:
        raise DataError(f"{source}: header only, no data rows")
    layout = _layout(header, f"{source}, line {header_line}", joint_names)
    return _parse(records[1:], header, layout, source, joint_names, rpy_unit)


def _read_text(path: str | os.PathLike, source: str) -> str:
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise DataError(f"{source}: cannot read ({e.strerror or e})") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise DataError(f"{source}: not UTF-8 text (undecodable byte at offset {e.start})") from None
    if "\0" in text:
        raise DataError(f"{source}: contains NUL bytes, not a text CSV file")
    return text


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


def _layout(header: list[str], at: str, joint_names: tuple[str, ...]) -> _Layout:
    seen: set[str] = set()
    for i, name in enumerate(header):
        if not name:
            raise DataError(f"{at}: column {i + 1} has an empty name")
        if name in seen:
            raise DataError(f"{at}: column {name!r} appears more than once")
        seen.add(name)
    missing = [j for j in joint_names if j not in seen]
    if missing:
        raise DataError(f"{at}: no column for chain joint(s) {_listed(missing)}")

    groups: dict[str, dict[int | None, dict[str, int]]] = {kind: {} for kind in _AXES}
    plane, payload, ignored = None, None, []
    for i, name in enumerate(header):
        if name in joint_names:
            continue  # a joint may be named like a marker column; the chain wins
        match = _GROUP_COLUMN.fullmatch(name)
        if match:
            axis, digits = match.groups()
            number = _marker_number(digits, name, at)
            groups[_KIND_OF_AXIS[axis]].setdefault(number, {})[axis] = i
        elif name == "plane":
            plane = i
        elif name == "payload":
            payload = i
        else:
            ignored.append(name)

    positions = groups["position"]
    if not positions:
        raise DataError(f"{at}: no marker columns ('x', 'y', 'z' or 'x1', 'y1', 'z1', ...)")
    numbers = _complete_groups(positions, "position", header, at)
    if numbers != [None] and numbers[-1] != len(numbers):
        gap = min(set(range(1, len(numbers) + 1)) - set(numbers))
        raise DataError(f"{at}: marker columns skip marker {gap} (no 'x{gap}', 'y{gap}', 'z{gap}')")
    markers = tuple(tuple(positions[n][a] for a in _AXES["position"]) for n in numbers)

    orientations: dict[int, tuple[int, str, tuple[int, ...]]] = {}
    for kind in ("quaternion", "rpy"):
        for n in _complete_groups(groups[kind], kind, header, at):
            column = header[next(iter(groups[kind][n].values()))]
            if n not in positions:
                raise DataError(f"{at}, column {column!r}: no position columns for this marker")
            k = numbers.index(n)
            if k in orientations:
                raise DataError(f"{at}, column {column!r}: marker has both quaternion and phi columns")
            orientations[k] = (k, kind, tuple(groups[kind][n][a] for a in _AXES[kind]))
    return _Layout(
        joints=tuple(header.index(j) for j in joint_names),
        markers=markers,
        orientations=tuple(orientations[k] for k in sorted(orientations)),
        plane=plane,
        ignored=tuple(ignored),
        payload=payload,
    )


def _marker_number(digits: str, name: str, at: str) -> int | None:
    if not digits:
        return None
    if digits[0] == "0" or len(digits) > len(str(_MAX_MARKER)):
        raise DataError(f"{at}, column {name!r}: markers are numbered 1, 2, ... without leading zeros")
    return int(digits)


def _complete_groups(
    groups: dict[int | None, dict[str, int]], kind: str, header: list[str], at: str
) -> list[int | None]:
    """Marker numbers of ``groups`` in order, after checking each group is whole."""
    if None in groups and len(groups) > 1:
        numbered = min(n for n in groups if n is not None)
        a, b = (header[next(iter(groups[n].values()))] for n in (None, numbered))
        raise DataError(f"{at}: columns {a!r} and {b!r} mix unnumbered and numbered markers")
    numbers = sorted(groups, key=lambda n: n or 0)
    for n in numbers:
        absent = [a for a in _AXES[kind] if a not in groups[n]]
        if absent:
            suffix = "" if n is None else str(n)
            present = [header[i] for i in groups[n].values()]
            raise DataError(
                f"{at}: marker columns {_listed(present)} need {_listed(a + suffix for a in absent)} too"
            )
    return numbers


@dataclass(frozen=True)
class _Row:
    """One data row, for parsing cells with a precise error location."""

    cells: list[str]
    header: list[str]
    at: str  # "file, line N"

    def number(self, i: int) -> float:
        cell = self.cells[i]
        if not cell:
            raise DataError(f"{self.at}, column {self.header[i]!r}: empty cell")
        value = float(cell) if _NUMBER.fullmatch(cell) else math.nan
        if not math.isfinite(value):
            raise DataError(f"{self.at}, column {self.header[i]!r}: {cell!r} is not a finite number")
        if abs(value) > MAX_MAGNITUDE:
            raise DataError(
                f"{self.at}, column {self.header[i]!r}: {cell} is beyond any robot "
                f"(magnitudes above {MAX_MAGNITUDE:g} m or rad are refused)"
            )
        return value

    def group(self, columns: tuple[int, ...], what: str) -> list[float] | None:
        """The group's numbers, or None when all its cells are empty."""
        empty = [self.header[i] for i in columns if not self.cells[i]]
        if len(empty) == len(columns):
            return None
        if empty:
            filled = [self.header[i] for i in columns if self.cells[i]]
            raise DataError(
                f"{self.at}, {what}: {_listed(empty)} empty but {_listed(filled)} not "
                "(leave all empty when not measured)"
            )
        return [self.number(i) for i in columns]


def _parse(
    records: list[tuple[int, list[str]]],
    header: list[str],
    layout: _Layout,
    source: str,
    joint_names: tuple[str, ...],
    rpy_unit: float = 1.0,
) -> MeasurementTable:
    fast = _parse_plain(records, header, layout, source, joint_names)
    if fast is not None:
        return fast
    n_rows, n_markers = len(records), len(layout.markers)
    joints = np.empty((n_rows, len(layout.joints)))
    points = np.full((n_rows, n_markers, 3), np.nan)
    orientations = np.full((n_rows, n_markers, 4), np.nan) if layout.orientations else None
    planes, payload = [], np.empty(n_rows)
    for r, (line, cells) in enumerate(records):
        at = f"{source}, line {line}"
        if len(cells) != len(header):
            raise DataError(f"{at}: {len(cells)} cells, expected {len(header)} (one per header column)")
        row = _Row([cell.strip() for cell in cells], header, at)
        joints[r] = [row.number(i) for i in layout.joints]
        for k, columns in enumerate(layout.markers):
            xyz = row.group(columns, f"marker {k + 1}")
            if xyz is not None:
                points[r, k] = xyz
        for k, kind, columns in layout.orientations:
            values = row.group(columns, f"orientation of marker {k + 1}")
            if values is None:
                continue
            if np.isnan(points[r, k, 0]):
                raise DataError(
                    f"{at}, columns {_listed(header[i] for i in columns)}: "
                    f"orientation of marker {k + 1} given but its position is empty"
                )
            orientations[r, k] = (_rpy_to_quaternion(*(rpy_unit * v for v in values)) if kind == "rpy"
                                  else _unit(values, row, columns))
        if layout.plane is not None:
            planes.append(row.cells[layout.plane])
        if layout.payload is not None:
            payload[r] = row.number(layout.payload)
    return MeasurementTable(
        source=source,
        joint_names=joint_names,
        joint_positions=_read_only(joints),
        points=_read_only(points),
        orientations=None if orientations is None else _read_only(orientations),
        planes=tuple(planes) if layout.plane is not None else None,
        ignored_columns=layout.ignored,
        lines=_read_only(np.array([line for line, _ in records], dtype=np.int64)),
        payload=None if layout.payload is None else _read_only(payload),
    )


def _parse_plain(records, header, layout: _Layout, source: str, joint_names) -> MeasurementTable | None:
    """The table at once when every cell is a finite number and there are only joints and markers.

    None otherwise: the row-by-row parse then reads the table, and says what
    is wrong and where if anything is.
    """
    if layout.orientations or layout.plane is not None or not records:
        return None
    if not _PLAIN_CELLS.fullmatch("".join(cell for _, cells in records for cell in cells)):
        return None  # anything but digits, points, signs and exponents (spaces, "nan", "1_0") is read row by row
    try:
        values = np.array([cells for _, cells in records], dtype=float)
    except ValueError:  # ragged rows, empty or non-numeric cells
        return None
    if values.ndim != 2 or values.shape[1] != len(header) or not np.isfinite(values).all():
        return None
    markers = np.array(layout.markers, dtype=int).reshape(-1, 3)
    if np.abs(values[:, [*layout.joints, *markers.ravel()]]).max(initial=0.0) > MAX_MAGNITUDE:
        return None  # the row-by-row parse names the cell
    return MeasurementTable(
        source=source,
        joint_names=joint_names,
        joint_positions=_read_only(values[:, list(layout.joints)]),
        points=_read_only(values[:, markers]),
        orientations=None,
        planes=None,
        ignored_columns=layout.ignored,
        lines=_read_only(np.array([line for line, _ in records], dtype=np.int64)),
        payload=None if layout.payload is None else _read_only(values[:, layout.payload].copy()),
    )


def _read_only(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False  # the table is frozen; so are its arrays
    return array


def _unit(q: list[float], row: _Row, columns: tuple[int, ...]) -> list[float]:
    norm = math.hypot(*q)
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise DataError(
            f"{row.at}, columns {_listed(row.header[i] for i in columns)}: quaternion norm {norm:.6g} "
            f"is not 1 (within {QUATERNION_NORM_TOLERANCE:g})"
        )
    # Leave quaternions that are already unit to rounding untouched, so that
    # written files read back bit for bit.
    return [v / norm for v in q] if abs(norm - 1.0) > 1e-12 else q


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


def _listed(names) -> str:
    return ", ".join(repr(n) for n in names)


# ----------------------------------------------------------------- writing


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
    metres in the measurement frame (NaN: marker not seen), ``orientations``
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
) -> bytes:
    """The file :func:`write_measurements` writes, as UTF-8 bytes (for a run's :class:`~pincal.io.outputs.Outputs`)."""
    text = _format_table(tuple(joint_names), joint_positions, points, orientations, extra_columns or {})
    return text.encode("utf-8")


def _format_table(
    joint_names: tuple[str, ...],
    joint_positions: np.ndarray,
    points: np.ndarray,
    orientations: np.ndarray | None,
    extra_columns: Mapping[str, Sequence],
) -> str:
    p = np.asarray(points, dtype=float)
    if p.ndim != 3 or p.shape[2] != 3 or 0 in p.shape:
        raise ValueError(f"points must have shape (N, K, 3) with N, K >= 1, got {p.shape}")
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
    for name, values in extra_columns.items():
        if _GROUP_COLUMN.fullmatch(name):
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
        for a, axis in enumerate(_AXES[kind]):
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
