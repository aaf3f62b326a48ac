"""Checking a measurement CSV: which header column holds what, and each cell against its column.

Every problem raises :class:`~pincal.errors.DataError` with one line naming
the file, the 1-based file line and the column. Reading the file and
building the table is :mod:`pincal.io.measurements_csv`.
"""

from __future__ import annotations

import math
import re

from pincal.records import dataclass
from pincal.errors import DataError

#: Magnitude beyond any robot [m or rad]: coordinates, readings and lengths must stay below it.
MAX_MAGNITUDE = 1e6
QUATERNION_NORM_TOLERANCE = 1e-3
#: A quaternion whose norm is 1 to this is unit to rounding: kept as written, so that files read back bit for bit.
QUATERNION_UNIT_ROUNDING = 1e-12

AXES = {
    "position": ("x", "y", "z"),
    "quaternion": ("qx", "qy", "qz", "qw"),
    "rpy": ("phix", "phiy", "phiz"),
    "bearing": ("hz", "zenith"),
    "pixel": ("u", "v"),
}
_KIND_OF_AXIS = {axis: kind for kind, axes in AXES.items() for axis in axes}
GROUP_COLUMN = re.compile(r"(phi[xyz]|q[xyzw]|[xyz]|hz|zenith|u|v)(\d*)")
#: Columns holding a name per row: the plane touched, the fixed point visited, the pair of rows a
#: distance joins, the session (instrument or fixture placement) of the row, the image file taken there.
NAME_COLUMNS = ("plane", "point", "pair", "session", "image")
#: Columns holding a length per row [m]: a ball bar's or a gauge's distance.
LENGTH_COLUMNS = ("distance",)
_MAX_MARKER = 999_999
# Stricter than float(): no 'nan', 'inf', '1_000', hex or non-ASCII digits.
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")


@dataclass(frozen=True, eq=False)  # a record of one run: compared by identity
class Layout:
    """Which header column holds what (all indices are header positions).

    Attributes:
        joints: The chain joints' columns, in chain order.
        markers: x, y, z columns per marker (or measured frame).
        orientations: (marker, kind, columns) of each orientation group.
        names: Name column -> its index, for the name columns present.
        distance: The ``distance`` column, or None.
        ignored: Names of the columns nothing reads.
        bearings: hz, zenith columns per target (bearing rows).
        pixels: u, v columns per target point (image rows).
        payload: The ``payload`` column (mass per row [kg]), or None.
    """

    joints: tuple[int, ...]
    markers: tuple[tuple[int, ...], ...]
    orientations: tuple[tuple[int, str, tuple[int, ...]], ...]
    names: dict[str, int]
    distance: int | None
    ignored: tuple[str, ...]
    bearings: tuple[tuple[int, ...], ...] = ()
    pixels: tuple[tuple[int, ...], ...] = ()
    payload: int | None = None

    @property
    def plane(self) -> int | None:
        return self.names.get("plane")


def layout(header: list[str], at: str, joint_names: tuple[str, ...]) -> Layout:
    """The header's layout, after checking it (``at``: "file, line N")."""
    seen: set[str] = set()
    for i, name in enumerate(header):
        if not name:
            raise DataError(f"{at}: column {i + 1} has an empty name")
        if name in seen:
            raise DataError(f"{at}: column {name!r} appears more than once")
        seen.add(name)
    missing = [j for j in joint_names if j not in seen]
    if missing:
        raise DataError(f"{at}: no column for chain joint(s) {listed(missing)}")

    groups: dict[str, dict[int | None, dict[str, int]]] = {kind: {} for kind in AXES}
    names, distance, payload, ignored = {}, None, None, []
    for i, name in enumerate(header):
        if name in joint_names:
            continue  # a joint may be named like a marker column; the chain wins
        match = GROUP_COLUMN.fullmatch(name)
        if match:
            axis, digits = match.groups()
            number = _marker_number(digits, name, at)
            groups[_KIND_OF_AXIS[axis]].setdefault(number, {})[axis] = i
        elif name in NAME_COLUMNS:
            names[name] = i
        elif name in LENGTH_COLUMNS:
            distance = i
        elif name == "payload":
            payload = i
        else:
            ignored.append(name)

    positions = groups["position"]
    if not positions and not (names.keys() & {"plane", "point", "image"} or distance is not None
                              or groups["bearing"] or groups["pixel"]):
        raise DataError(f"{at}: no marker columns ('x', 'y', 'z' or 'x1', 'y1', 'z1', ...), no 'hz', 'zenith' or "
                        "'u', 'v' columns and no 'plane', 'point', 'distance' or 'image' column: nothing is measured")
    markers = _numbered(groups, "position", header, at)
    numbers = _complete_groups(positions, "position", header, at)

    orientations: dict[int, tuple[int, str, tuple[int, ...]]] = {}
    for kind in ("quaternion", "rpy"):
        for n in _complete_groups(groups[kind], kind, header, at):
            column = header[next(iter(groups[kind][n].values()))]
            if n not in positions:
                raise DataError(f"{at}, column {column!r}: no position columns for this marker")
            k = numbers.index(n)
            if k in orientations:
                raise DataError(f"{at}, column {column!r}: marker has both quaternion and phi columns")
            orientations[k] = (k, kind, tuple(groups[kind][n][a] for a in AXES[kind]))
    bearings, pixels = _numbered(groups, "bearing", header, at), _numbered(groups, "pixel", header, at)
    if sum(bool(g) for g in (markers, bearings, pixels or "image" in names)) > 1:
        raise DataError(f"{at}: a file holds one of marker coordinates, bearings ('hz', 'zenith'), image points "
                        "('u', 'v') or images ('image'); give each in its own file")
    return Layout(
        joints=tuple(header.index(j) for j in joint_names),
        markers=markers,
        orientations=tuple(orientations[k] for k in sorted(orientations)),
        names=names,
        distance=distance,
        ignored=tuple(ignored),
        bearings=bearings,
        pixels=pixels,
        payload=payload,
    )


def _numbered(groups: dict, kind: str, header: list[str], at: str) -> tuple[tuple[int, ...], ...]:
    """The columns of each numbered group of ``kind`` (1, 2, ... without gaps), after checking each is whole."""
    numbers = _complete_groups(groups[kind], kind, header, at)
    if numbers and numbers != [None] and numbers[-1] != len(numbers):
        gap = min(set(range(1, len(numbers) + 1)) - set(numbers))
        word = {"position": "marker", "bearing": "bearing target", "pixel": "image point"}[kind]
        raise DataError(f"{at}: {word.split()[0]} columns skip {word} {gap} (no {listed(a + str(gap) for a in AXES[kind])})")
    return tuple(tuple(groups[kind][n][a] for a in AXES[kind]) for n in numbers)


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
        absent = [a for a in AXES[kind] if a not in groups[n]]
        if absent:
            suffix = "" if n is None else str(n)
            present = [header[i] for i in groups[n].values()]
            raise DataError(
                f"{at}: marker columns {listed(present)} need {listed(a + suffix for a in absent)} too"
            )
    return numbers


@dataclass(frozen=True, eq=False)  # a record of one run: compared by identity
class Row:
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

    def optional_number(self, i: int) -> float:
        """The cell's number, or NaN when it is empty."""
        return self.number(i) if self.cells[i] else math.nan

    def group(self, columns: tuple[int, ...], what: str) -> list[float] | None:
        """The group's numbers, or None when all its cells are empty."""
        empty = [self.header[i] for i in columns if not self.cells[i]]
        if len(empty) == len(columns):
            return None
        if empty:
            filled = [self.header[i] for i in columns if self.cells[i]]
            raise DataError(
                f"{self.at}, {what}: {listed(empty)} empty but {listed(filled)} not "
                "(leave all empty when not measured)"
            )
        return [self.number(i) for i in columns]

    def unit_quaternion(self, q: list[float], columns: tuple[int, ...]) -> list[float]:
        norm = math.hypot(*q)
        if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
            raise DataError(
                f"{self.at}, columns {listed(self.header[i] for i in columns)}: quaternion norm {norm:.6g} "
                f"is not 1 (within {QUATERNION_NORM_TOLERANCE:g})"
            )
        return [v / norm for v in q] if abs(norm - 1.0) > QUATERNION_UNIT_ROUNDING else q


def listed(names) -> str:
    return ", ".join(repr(n) for n in names)
