"""Measurement data: warnings for what looks suspicious (the data may be right), errors for what cannot all be right.

:func:`substance_problems` is the one check of a file's substance that
every command reading measured rows applies (calibrate, validate,
import-bag's output): units that look wrong (:mod:`pincal.io.units`),
lengths that cannot be lengths (negative, or one in millimetres among
metres) and payload masses below zero, each with file, line and column.
Units that disagree between files and flags, and campaigns whose parts
cannot be estimated, are refused here too, with file and line.
"""

from __future__ import annotations

import numpy as np

from pincal.errors import DataError
from pincal.io.units import MILLIMETRE_HINT, _median, degree_bound, unit_problems
from pincal.model.robot import Robot


def substance_problems(robot: Robot, table) -> list[str]:
    """What in ``table`` (already in metres and radians) looks wrong in substance, each with place and evidence.

    Units that look like millimetres or degrees (a flag converts them, or
    ``--force`` reads the file as it is), and one length above
    :data:`~pincal.io.units.MILLIMETRE_HINT` among metres (a cell in
    millimetres). What cannot be right at all is raised, never returned:
    a negative ``distance`` or a negative ``payload`` mass.

    Raises:
        DataError: A negative length or mass, with file, line and column.
    """
    _refuse_negative(table, "distance", table.distances, "is negative; a length is at least 0")
    _refuse_negative(table, "payload", table.payload, "kg is a negative mass")
    out = unit_problems(robot, table)
    if table.distances is not None and not any("millimetres" in p for p in out):
        values = table.distances
        finite = np.isfinite(values)
        large = np.flatnonzero(finite & (values > MILLIMETRE_HINT))
        if large.size:
            k = int(large[0])
            out.append(f"{table.source}, line {int(table.lines[k])}, column 'distance': {values[k]:g} looks like "
                       f"millimetres beside the other lengths in metres (median {_median(np.abs(values[finite])):.4g}); "
                       "give every length in metres")
    return out


def _refuse_negative(table, column: str, values: np.ndarray | None, what: str) -> None:
    if values is None:
        return
    negative = np.flatnonzero(np.isfinite(values) & (values < 0.0))
    if negative.size:
        k = int(negative[0])
        raise DataError(f"{table.source}, line {int(table.lines[k])}, column '{column}': {values[k]:g} {what}")


def check_known_length(flag: str, value: float) -> None:
    """Refuse a known length [m] given on the command line that cannot be one (millimetres: :func:`check_units`)."""
    if not value > 0.0:
        raise DataError(f"{flag}: the distance {value:g} must be a positive length in metres")


def data_warnings(robot: Robot, table) -> list[str]:
    """What looks wrong in a measurement table but may be right: readings outside the joint limits."""
    out = []
    for k, joint in enumerate(robot.chain):
        readings = table.joint_positions[:, k]
        outside = (readings < joint.lower - 1e-9) | (readings > joint.upper + 1e-9)
        if outside.any():
            lines = ", ".join(str(int(line)) for line in table.lines[outside][:5])
            out.append(f"{table.source}, column '{joint.name}': {int(outside.sum())} rows outside the joint limits "
                       f"[{joint.lower:g}, {joint.upper:g}] (lines {lines}{' ...' if outside.sum() > 5 else ''})")
    return out


def check_units(robot: Robot, tables, known_lengths: dict[str, float] | None = None) -> None:
    """Refuse lengths in several units: coordinates, distances and known lengths all in metres, or one line why.

    Each source of lengths (a file's marker coordinates, a file's
    ``distance`` column, a ``--point-distance``) whose median magnitude is
    above :data:`MILLIMETRE_HINT` looks like millimetres; metres and
    millimetres together cannot both be right. Readings in degrees beside
    readings in radians likewise.
    """
    lengths = []
    for table in tables:
        coordinates = table.points[np.isfinite(table.points)]
        if coordinates.size:
            lengths.append((f"{table.source} (marker coordinates)", _median(np.abs(coordinates))))
        if table.distances is not None and np.isfinite(table.distances).any():
            lengths.append((f"{table.source} (column 'distance')", _median(np.abs(table.distances[np.isfinite(table.distances)]))))
    for name, value in (known_lengths or {}).items():
        lengths.append((name, abs(value)))
    millimetres = [(w, v) for w, v in lengths if v > MILLIMETRE_HINT]
    metres = [(w, v) for w, v in lengths if v <= MILLIMETRE_HINT]
    if millimetres and metres:
        (a, va), (b, vb) = millimetres[0], metres[0]
        raise DataError(f"mixed units: {a} look like millimetres (median |value| {va:.4g}) but {b} like metres "
                        f"(median {vb:.4g}); give every length in metres")
    for name, value in (known_lengths or {}).items():  # a flag's length is metres: no --units converts it
        if abs(value) > MILLIMETRE_HINT:
            raise DataError(f"{name}: the distance {value:g} m looks like millimetres (no artefact is {value:g} m "
                            "long); give it in metres")
    degrees = [t.source for t in tables if _looks_like_degrees(robot, t)]
    radians = [t.source for t in tables if not _looks_like_degrees(robot, t)]
    if degrees and radians:
        raise DataError(f"mixed units: the joint readings of {degrees[0]} look like degrees but those of {radians[0]} "
                        "like radians; give every reading in radians")


def _looks_like_degrees(robot: Robot, table) -> bool:
    return any(not joint.prismatic and np.max(np.abs(table.joint_positions[:, k])) > degree_bound(joint.lower, joint.upper)
               for k, joint in enumerate(robot.chain))


def check_parts(parts) -> None:
    """Refuse, with file and line, a fixed point named on one row only and a session with too few rows."""
    rows: dict[str, list[tuple[str, int, bool]]] = {}
    for part in parts:
        model = part.model
        for name, line in zip(getattr(model, "points", ()) if model.point_names else (), part.lines):
            rows.setdefault(name, []).append((part.source, int(line), hasattr(model, "lengths")))
    for name, visits in rows.items():
        fixed = [v for v in visits if not v[2]]
        if len(fixed) == 1 and len(visits) == 1:
            source, line, _ = fixed[0]
            raise DataError(f"{source}, line {line}, column 'point': point '{name}' is named on this row only; "
                            "a fixed point needs two rows or more (check its spelling)")
        if not fixed and len(visits) < 4:
            source, line, _ = visits[0]
            raise DataError(f"{source}, line {line}, column 'point': pivot '{name}' has {len(visits)} ball-bar rows; "
                            "its place (3 unknowns) needs 4 or more")
    sessions: dict[str, list] = {}
    for part in parts:
        sessions.setdefault(part.model.session, []).append(part)
    if len(sessions) > 1:
        for name, members in sessions.items():
            count = sum(p.model.n_rows for p in members)
            residuals = sum(p.model.n_residuals for p in members)
            if count < 3 or residuals <= 6:
                files = ", ".join(dict.fromkeys(p.source for p in members))
                raise DataError(f"{files}: session '{name}' has {count} rows ({residuals} residuals): too few to place "
                                "its measurement frame (at least 3 rows and more than 6 residuals)")
