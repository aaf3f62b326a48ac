"""Target tables for compensation, and the command tables it writes.

Target file (``pincal compensate --targets T.csv``), CSV with a header, in
the measurement files' dialect (UTF-8, comma separated, blank lines skipped,
metres and radians):

* **joint targets**: one column per chain joint, named as in the URDF; each
  row is a configuration of the nominal model (a taught or computed program);
* **pose targets**: the tool frame's pose, ``x, y, z`` [m] with a unit
  quaternion ``qx, qy, qz, qw`` or URDF roll-pitch-yaw ``phix, phiy, phiz``
  [rad]; optionally one column per chain joint as the seed of each row.

Other columns are ignored and named. Values that look like millimetres or
degrees are refused: the result would be wrong.

Command file (``--out C.csv``): one row per reached target, ``line`` (the
target's line in T.csv), the commands (one column per chain joint),
``correction_JOINT`` per joint (command minus what the nominal model would
be sent), ``residual_position`` [m] and ``residual_orientation`` [rad] (the
calibrated model's predicted tool error at the command).
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Sequence

import numpy as np

from pincal.records import dataclass
from pincal.errors import DataError
from pincal.io.units import MILLIMETRE_HINT, degree_bound
from pincal.io.files import write_atomically
from pincal.io.csv_checks import MAX_MAGNITUDE, QUATERNION_NORM_TOLERANCE, Row as _Row, listed as _listed
from pincal.io.measurements_csv import (_PLAIN_CELLS, _read_text, _records, _rpy_to_quaternion, data_lines,
                                       plain_text_table)
from pincal.model.robot import Robot

_POSITION = ("x", "y", "z")
_QUATERNION = ("qx", "qy", "qz", "qw")
_RPY = ("phix", "phiy", "phiz")


@dataclass(frozen=True, eq=False)
class TargetTable:
    """Targets read from one file.

    Attributes:
        source: The file, as named.
        kind: ``"joints"`` or ``"poses"``.
        joint_positions: (N, n) joint targets, or pose seeds [rad] / [m]; None for poses without seed columns.
        positions: (N, 3) tool positions [m] (poses), else None.
        quaternions: (N, 4) unit quaternions (x, y, z, w) of the tool orientation (poses), else None.
        ignored_columns: Columns that were not read.
        lines: (N,) 1-based file line of each row.
    """

    source: str
    kind: str
    joint_positions: np.ndarray | None
    positions: np.ndarray | None
    quaternions: np.ndarray | None
    ignored_columns: tuple[str, ...]
    lines: np.ndarray

    @property
    def n_rows(self) -> int:
        return len(self.lines)


def read_targets(path: str | os.PathLike, robot: Robot) -> TargetTable:
    """Read joint or pose targets for ``robot``'s chain (the kind is told by the columns)."""
    source = os.fsdecode(path)
    text = _read_text(path, source)
    plain = plain_text_table(text)
    if plain is not None:  # a header over plain numbers: the records are built only if a row must be read alone
        header, records, at = [cell.strip() for cell in plain[0]], None, f"{source}, line 1"
    else:
        records = _records(text, source)
        if len(records) < 2:
            raise DataError(f"{source}: {'empty file' if not records else 'header only, no data rows'}")
        header, at = [cell.strip() for cell in records[0][1]], f"{source}, line {records[0][0]}"
    _check_header(header, at)
    names = robot.joint_names
    pose_columns = [c for c in header if c in _POSITION + _QUATERNION + _RPY]
    joints = [c for c in names if c in header]
    if pose_columns:
        orientation = _pose_layout(header, at)
        if joints and len(joints) != len(names):
            missing = [c for c in names if c not in header]
            raise DataError(f"{at}: seed columns need every chain joint; no column for {_listed(missing)}")
    elif len(joints) != len(names):
        missing = [c for c in names if c not in header]
        raise DataError(f"{at}: no column for chain joint(s) {_listed(missing)} (joint targets), "
                        "and no x, y, z, qx, qy, qz, qw columns (pose targets)")
    used = set(joints) | set(pose_columns)
    cells = _Cells(text, header, source, records, None if plain is None else plain[1])
    lines = cells.lines
    joint_positions = _joint_values(cells, header, joints, robot, source, lines) if joints else None
    positions = quaternions = None
    if pose_columns:
        positions, quaternions = _pose_values(cells, header, orientation)
        _check_metres(positions, source)
    return TargetTable(
        source=source,
        kind="poses" if pose_columns else "joints",
        joint_positions=joint_positions,
        positions=positions,
        quaternions=quaternions,
        ignored_columns=tuple(c for c in header if c not in used),
        lines=lines,
    )


def _check_header(header: list[str], at: str) -> None:
    seen = set()
    for i, name in enumerate(header):
        if not name:
            raise DataError(f"{at}: column {i + 1} has an empty name")
        if name in seen:
            raise DataError(f"{at}: column {name!r} appears more than once")
        seen.add(name)


def _pose_layout(header: list[str], at: str) -> tuple[str, ...]:
    """The orientation columns of a pose table, after checking the pose columns are whole."""
    missing = [c for c in _POSITION if c not in header]
    if missing:
        raise DataError(f"{at}: pose targets need columns x, y, z; missing {_listed(missing)}")
    kinds = [axes for axes in (_QUATERNION, _RPY) if any(c in header for c in axes)]
    if len(kinds) != 1:
        raise DataError(f"{at}: pose targets need an orientation, qx, qy, qz, qw or phix, phiy, phiz "
                        f"({'both given' if kinds else 'none given'})")
    absent = [c for c in kinds[0] if c not in header]
    if absent:
        raise DataError(f"{at}: orientation columns need {_listed(absent)} too")
    return kinds[0]


class _Cells:
    """A target file's data records: all at once where every cell is a plain number, else row by row."""

    def __init__(self, text: str, header: list[str], source: str, records: list[tuple[int, list[str]]] | None,
                 values: np.ndarray | None = None) -> None:
        """``values``: every data cell's number, where the text is plain
        (:func:`~pincal.io.measurements_csv.plain_text_table`); else ``records``, the text's (the header's first)."""
        self._text, self._header, self._source, self._records = text, header, source, records
        if values is None:
            self.table, self.lines = None, np.array([line for line, _ in self._data_records()], dtype=np.int64)
        else:
            self.table, self.lines = _within_range(values), data_lines(len(values))
        self._rows: list[_Row] = []

    def _data_records(self) -> list[tuple[int, list[str]]]:
        if self._records is None:
            self._records = _records(self._text, self._source)
        return self._records[1:]

    @property
    def rows(self) -> list[_Row]:
        """Each record as a checked row (built on first use: what names a bad cell's line and column)."""
        if not self._rows:
            for line, cells in self._data_records():
                if len(cells) != len(self._header):
                    raise DataError(f"{self._source}, line {line}: {len(cells)} cells, expected {len(self._header)} "
                                    "(one per header column)")
                self._rows.append(_Row([c.strip() for c in cells], self._header, f"{self._source}, line {line}"))
        return self._rows

    def plain(self, columns: list[int]) -> np.ndarray | None:
        """(N, len(columns)) these columns when every one of their cells is a plain finite number, else None."""
        return self.table[:, columns] if self.table is not None else _plain_numbers(self.rows, columns)


def _within_range(values: np.ndarray) -> np.ndarray | None:
    """``values`` unless one is beyond :data:`MAX_MAGNITUDE` (then None: the rows are read one by one, to name it)."""
    return values if np.abs(values).max(initial=0.0) <= MAX_MAGNITUDE else None


def _joint_values(cells: _Cells, header, joints, robot: Robot, source: str, lines: np.ndarray) -> np.ndarray:
    columns = [header.index(j) for j in robot.joint_names]
    values = cells.plain(columns)
    if values is None:  # some cell is not a plain number: read cell by cell, to say which and where
        values = np.array([[row.number(i) for i in columns] for row in cells.rows])
    for k, joint in enumerate(robot.chain):
        largest = np.max(np.abs(values[:, k]))
        if not joint.prismatic and largest > degree_bound(joint.lower, joint.upper):
            line = int(lines[np.argmax(np.abs(values[:, k]))])
            raise DataError(f"{source}, line {line}, column '{joint.name}': {largest:g} looks like degrees; "
                            "joint values are radians")
    return values


def _plain_numbers(rows, columns: list[int]) -> np.ndarray | None:
    """(N, len(columns)) the cells at once when every one is a plain finite number, else None."""
    cells = [[row.cells[i] for i in columns] for row in rows]
    if not _PLAIN_CELLS.fullmatch("".join("".join(c) for c in cells)):
        return None
    try:
        values = np.array(cells, dtype=float)
    except ValueError:  # empty cells, lone signs or points
        return None
    # Beyond any robot, or not finite: read cell by cell, whose message names the line and column.
    return values if np.isfinite(values).all() and np.abs(values).max(initial=0.0) <= MAX_MAGNITUDE else None


def _pose_values(cells: _Cells, header, orientation: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    position_columns = [header.index(c) for c in _POSITION]
    orientation_columns = [header.index(c) for c in orientation]
    values = cells.plain(position_columns + orientation_columns)
    if values is not None and orientation == _QUATERNION:
        norms = np.linalg.norm(values[:, 3:], axis=1)
        if np.all(np.abs(norms - 1.0) <= QUATERNION_NORM_TOLERANCE):
            return values[:, :3], values[:, 3:] / norms[:, None]
    # something to report, or roll-pitch-yaw: row by row
    positions, quaternions = [], []
    for row in cells.rows:
        positions.append([row.number(i) for i in position_columns])
        angles = [row.number(i) for i in orientation_columns]
        quaternions.append(_rpy_to_quaternion(*angles) if orientation == _RPY
                           else row.unit_quaternion(angles, tuple(orientation_columns)))
    return np.array(positions), np.array(quaternions)


def _check_metres(positions: np.ndarray, source: str) -> None:
    median = float(np.sort(np.abs(positions).reshape(-1))[positions.size // 2])
    if median > MILLIMETRE_HINT:
        raise DataError(f"{source}: pose positions look like millimetres (median |value| {median:.0f}); "
                        "positions are metres")


def format_commands(joint_names: Sequence[str], compensation, lines: np.ndarray) -> bytes:
    """The command table (reached rows only) as CSV bytes, numbers at full precision."""
    reached = compensation.reached
    header = ["line", *joint_names, *(f"correction_{name}" for name in joint_names),
              "residual_position", "residual_orientation"]
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    rows = np.flatnonzero(reached)
    numbers = np.hstack([compensation.commands[rows], compensation.corrections[rows],
                         compensation.residual_position[rows, None], compensation.residual_orientation[rows, None]])
    # repr of Python floats is the shortest text that reads back exactly; empty where no number (NaN).
    # Numbers need no quoting: rows without NaN are joined as they are, the others through the writer.
    finite = np.isfinite(numbers).all(axis=1)
    for line, values, plain in zip(lines[rows].tolist(), numbers.tolist(), finite.tolist()):
        if plain:
            out.write(f"{line},{','.join(map(repr, values))}\n")
        else:
            writer.writerow([str(line), *("" if v != v else repr(v) for v in values)])
    return out.getvalue().encode("utf-8")


def write_commands(path: str | os.PathLike, joint_names: Sequence[str], compensation, lines: np.ndarray) -> None:
    """Write :func:`format_commands` atomically."""
    write_atomically(path, format_commands(joint_names, compensation, lines))
