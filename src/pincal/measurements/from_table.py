"""Measurement models from a measurement table (what a CSV file holds).

Each row is of one kind, told by which of its cells are filled; the kinds
are in one table, :data:`ROW_KINDS`:

=============================  =====================================================
filled cells                    kind
=============================  =====================================================
marker coordinates              marker positions (:class:`PositionMeasurements`)
coordinates and a plane name    marker positions (a reference hole of the table)
coordinates and orientations    poses of measured frames (:class:`PoseMeasurements`)
a plane name                    a contact of marker 1 with that plane (:class:`PlaneContacts`)
a point name                    marker 1 at that fixed point (:class:`FixedPoints`)
a point name and a distance     a ball-bar length from that pivot (:class:`BallBar`)
a pair name (and a distance)    one end of a distance between two rows (:class:`DistanceMeasurements`)
bearings (hz, zenith)           angles of targets from a station (:class:`Bearings`)
image points (u, v)             pixels of a target's points in a camera (:class:`ImagePoints`)
=============================  =====================================================

Rows are grouped by session (the ``session`` column, else the file's
session), and each (session, kind) gives one model.
"""

from __future__ import annotations

from dataclasses import field

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.errors import DataError
from pincal.io.units import ARCSEC
from pincal.measurements.vocabulary import INTRINSICS, MOUNTS, POSE_DIRECTIONS

# Each kind's model is imported by its builder: a file of one kind imports that one (and the command starts sooner).


@dataclass(frozen=True)
class ReadOptions:
    """How to read one file's rows.

    Attributes:
        sigma: Noise of one position coordinate, a contact's distance, a seat in a socket, a length [m].
        lever: Length [m] that weighs one radian of orientation error (pose rows).
        session: The session of the file's rows when it has no ``session`` column.
        pose_direction: One of :data:`POSE_DIRECTIONS`.
        angle_sigma: Noise of one bearing angle [rad].
        pixel_sigma: Noise of one image coordinate [px].
        camera: The camera of image rows (:class:`~pincal.measurements.camera.CameraModel`), or None.
        target: (J, 3) the target's points [m] of image rows, or None.
        mount: How the camera of image rows is mounted (``fixed`` or ``wrist``).
        payload: Read each row's payload mass [kg] from the table's ``payload``
            column (for the compliance joint error model; marker and pose rows).
        intrinsics: How image rows' camera intrinsics are taken (``fixed``, ``prior``, ``free``; None: ``prior``
            with a camera, ``free`` without, started by OpenCV's calibration).
        image_size: (width, height) of the images [px], for the start without a camera, or None.
        rational: Estimate the rational distortion model (k4, k5, k6).
        prior_px: The camera file's uncertainty at the image's edge [px] (``intrinsics=prior``).
        board: The :class:`~pincal.io.boards.Board` the target is (to detect it in images), or None.
    """

    sigma: float
    lever: float = 0.1
    session: str = ""
    pose_direction: str = "frame-in-instrument"
    angle_sigma: float = 5 * ARCSEC
    pixel_sigma: float = 0.5
    camera: object = None
    target: np.ndarray | None = field(default=None, compare=False)
    mount: str = "fixed"
    payload: bool = False
    intrinsics: str | None = None
    image_size: tuple[int, int] | None = None
    rational: bool = False
    prior_px: float = 1.0
    board: object = None

    def __post_init__(self) -> None:
        if not (self.sigma > 0 and np.isfinite(self.sigma)):
            raise DataError(f"the noise must be a positive number of metres, not {self.sigma}")
        if not (self.lever > 0 and np.isfinite(self.lever)):
            raise DataError(f"the lever must be a positive number of metres, not {self.lever}")
        if not (self.pixel_sigma > 0 and np.isfinite(self.pixel_sigma)):
            raise DataError(f"the pixel noise must be a positive number, not {self.pixel_sigma}")
        if self.mount not in MOUNTS:
            raise DataError(f"the camera mount must be {' or '.join(MOUNTS)}, not '{self.mount}'")
        if not (self.angle_sigma > 0 and np.isfinite(self.angle_sigma)):
            raise DataError(f"the angle noise must be a positive number, not {self.angle_sigma}")
        if self.pose_direction not in POSE_DIRECTIONS:
            raise DataError(f"pose direction must be {' or '.join(POSE_DIRECTIONS)}, not '{self.pose_direction}'")
        if self.intrinsics not in (None, *INTRINSICS):
            raise DataError(f"intrinsics must be {', '.join(INTRINSICS)}, not '{self.intrinsics}'")
        if self.intrinsics in ("fixed", "prior") and self.camera is None:
            raise DataError(f"intrinsics={self.intrinsics} needs the camera file (camera=FILE) that holds them")
        if not (self.prior_px > 0 and np.isfinite(self.prior_px)):
            raise DataError(f"the camera's prior uncertainty must be a positive number of pixels, not {self.prior_px}")


@dataclass(frozen=True, eq=False)
class TablePart:
    """One model made from a table, and where its rows are in the file.

    Attributes:
        model: The measurement model.
        source: The file.
        lines: (model rows,) the file line of each of its rows (a distance: its pair's first row).
    """

    model: object
    source: str
    lines: np.ndarray


def model_from_table(table, sigma: float, lever: float = 0.1, payload: bool = False):
    """The measurement model(s) of a table, one session: one model, or a list when it holds several kinds.

    ``payload``: read each row's payload mass from the table's ``payload`` column.
    """
    models = [part.model for part in parts_from_table(table, ReadOptions(sigma, lever, payload=payload))]
    return models[0] if len(models) == 1 else models


def parts_from_table(table, options: ReadOptions) -> list[TablePart]:
    """The models of a :class:`~pincal.io.measurements_csv.MeasurementTable`, by session and kind."""
    kinds = _row_kinds(table)
    sessions = _row_sessions(table, options)
    if options.payload:
        _check_payload(table, kinds)
    parts = []
    for session in dict.fromkeys(sessions):
        for kind in dict.fromkeys(kinds):
            rows = np.flatnonzero((np.array(sessions) == session) & (np.array(kinds) == kind))
            if rows.size:
                parts += _BUILDERS[kind](table, rows, options, session)
    return parts


#: Which cells a row fills -> its kind (see the module docstring).
ROW_KINDS = {
    frozenset({"coordinates"}): "markers",
    frozenset({"coordinates", "plane"}): "markers",
    frozenset({"coordinates", "orientation"}): "poses",
    frozenset({"plane"}): "contacts",
    frozenset({"point"}): "fixed points",
    frozenset({"point", "distance"}): "ball bar",
    frozenset({"pair", "distance"}): "distances",
    frozenset({"pair"}): "distances",
    frozenset({"bearing"}): "bearings",
    frozenset({"pixel"}): "images",
}

_KINDS_TEXT = ("marker coordinates; coordinates and orientations (poses); a plane; a point (fixed point); "
               "a point and a distance (ball bar); a pair and a distance (distance between two rows); "
               "bearings (hz, zenith); image points (u, v)")


def _row_kinds(table) -> list[str]:
    filled = _filled(table)
    measures_names = any(n is not None for n in (table.planes, table.fixed_points, table.pairs)) or \
        table.distances is not None
    kinds = []
    for r, cells in enumerate(filled):
        if not cells and not measures_names:  # no marker seen in this row: it gives no residual
            kinds.append("bearings" if table.angles is not None else "images" if table.pixels is not None else
                         "poses" if table.orientations is not None else "markers")
            continue
        kind = ROW_KINDS.get(frozenset(cells))
        if kind is None or (kind == "markers" and table.orientations is not None):
            raise DataError(f"{_at(table, r)}: a row fills {', '.join(sorted(cells)) or 'no measurement cell'}, "
                            f"which is none of the row kinds ({_KINDS_TEXT})")
        kinds.append(kind)
    return kinds


def _filled(table) -> list[set[str]]:
    """Per row, which kinds of measurement cells it fills."""
    n = table.n_rows
    columns = {
        "coordinates": np.isfinite(table.points[:, :, 0]).any(axis=1) if table.n_markers else np.zeros(n, bool),
        "orientation": np.zeros(n, bool) if table.orientations is None else np.isfinite(table.orientations[:, :, 0]).any(axis=1),
        "distance": np.zeros(n, bool) if table.distances is None else np.isfinite(table.distances),
        "bearing": np.zeros(n, bool) if table.angles is None else np.isfinite(table.angles[:, :, 0]).any(axis=1),
        "pixel": np.zeros(n, bool) if table.pixels is None else np.isfinite(table.pixels[:, :, 0]).any(axis=1),
    }
    for name, values in (("plane", table.planes), ("point", table.fixed_points), ("pair", table.pairs)):
        columns[name] = np.zeros(n, bool) if values is None else np.array([bool(v) for v in values], bool)
    return [{name for name, mask in columns.items() if mask[r]} for r in range(n)]


def _row_sessions(table, options: ReadOptions) -> list[str]:
    if table.sessions is None:
        return [options.session] * table.n_rows
    for r, name in enumerate(table.sessions):
        if not name:
            raise DataError(f"{_at(table, r)}, column 'session': empty cell (name the row's session)")
    return list(table.sessions)


def _at(table, r: int) -> str:
    return f"{table.source}, line {int(table.lines[r])}"


def _part(model, table, rows: np.ndarray) -> TablePart:
    return TablePart(model, table.source, np.asarray(table.lines)[rows])


def _check_payload(table, kinds: list[str]) -> None:
    if table.payload is None:
        raise DataError(f"{table.source}: --payload column needs a 'payload' column (mass per row [kg])")
    other = [r for r, kind in enumerate(kinds) if kind not in ("markers", "poses")]
    if other:
        raise DataError(f"{_at(table, other[0])}: a payload per row is read with marker and pose rows only, "
                        f"not {kinds[other[0]]} (give --payload MASS)")


def _payload(table, rows, options: ReadOptions) -> np.ndarray | None:
    return np.array(table.payload[rows]) if options.payload else None


def _markers(table, rows, options: ReadOptions, session: str) -> list[TablePart]:
    from pincal.measurements.position import PositionMeasurements

    model = PositionMeasurements(table.joint_positions[rows], table.points[rows], options.sigma,
                                 _payload(table, rows, options), session=session)
    return [_part(model, table, rows)]


def _poses(table, rows, options: ReadOptions, session: str) -> list[TablePart]:
    from pincal.measurements.pose import PoseMeasurements

    seen = np.isfinite(table.points[rows, :, 0])
    oriented = np.isfinite(table.orientations[rows, :, 0])
    if (seen & ~oriented).any():
        r, k = np.argwhere(seen & ~oriented)[0]
        raise DataError(f"{_at(table, rows[r])}: a pose row needs both position and orientation "
                        f"(measured frame {k + 1} has a position only)")
    positions = np.array(table.points[rows])
    rotations = np.full(positions.shape + (3,), np.nan)
    for r, k in np.argwhere(seen):
        x, y, z, w = table.orientations[rows[r], k]
        rotations[r, k] = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
        if options.pose_direction == "instrument-in-frame":  # the row is the instrument in the measured frame
            rotations[r, k] = rotations[r, k].T
            positions[r, k] = -rotations[r, k] @ positions[r, k]
    if positions.shape[1] == 1:  # one measured frame: the (N, 3) arrays of a single-frame model
        positions, rotations = positions[:, 0], rotations[:, 0]
    model = PoseMeasurements(table.joint_positions[rows], positions, rotations, options.sigma, options.lever,
                             _payload(table, rows, options), session=session)
    return [_part(model, table, rows)]


def _contacts(table, rows, options: ReadOptions, session: str) -> list[TablePart]:
    from pincal.measurements.plane import PlaneContacts

    model = PlaneContacts(table.joint_positions[rows], tuple(table.planes[r] for r in rows), options.sigma,
                          session=session)
    return [_part(model, table, rows)]


def _fixed_points(table, rows, options: ReadOptions, session: str) -> list[TablePart]:
    from pincal.measurements.fixed_point import FixedPoints

    model = FixedPoints(table.joint_positions[rows], tuple(table.fixed_points[r] for r in rows), options.sigma,
                        session=session)
    return [_part(model, table, rows)]


def _ball_bar(table, rows, options: ReadOptions, session: str) -> list[TablePart]:
    from pincal.measurements.ball_bar import BallBar

    model = BallBar(table.joint_positions[rows], tuple(table.fixed_points[r] for r in rows),
                    np.array(table.distances[rows]), options.sigma, session=session)
    return [_part(model, table, rows)]


def _distances(table, rows, options: ReadOptions, session: str) -> list[TablePart]:
    """Pairs of rows (the same name in the ``pair`` column) whose tool points are ``distance`` apart."""
    from pincal.measurements.distance import DistanceMeasurements

    pairs: dict[str, list[int]] = {}
    for r in rows:
        pairs.setdefault(table.pairs[r], []).append(int(r))
    firsts, seconds, lengths = [], [], []
    for name, members in pairs.items():
        if len(members) != 2:
            lines = ", ".join(str(int(table.lines[r])) for r in members)
            raise DataError(f"{table.source}: pair '{name}' is named on {len(members)} row(s) (lines {lines}); "
                            "a distance joins exactly two rows")
        given = [float(table.distances[r]) for r in members if np.isfinite(table.distances[r])]
        if not given:
            raise DataError(f"{_at(table, members[0])}: pair '{name}' has no distance on either of its rows")
        if len(given) == 2 and abs(given[0] - given[1]) > 1e-12 * max(abs(given[0]), 1.0):
            raise DataError(f"{_at(table, members[1])}, column 'distance': pair '{name}' gives {given[1]!r} here "
                            f"and {given[0]!r} on line {int(table.lines[members[0]])}")
        firsts.append(members[0])
        seconds.append(members[1])
        lengths.append(given[0])
    model = DistanceMeasurements(table.joint_positions[firsts], table.joint_positions[seconds], np.array(lengths),
                                 options.sigma, session=session)
    return [_part(model, table, np.array(firsts))]


def _bearings(table, rows, options: ReadOptions, session: str) -> list[TablePart]:
    from pincal.measurements.bearing import Bearings

    model = Bearings(table.joint_positions[rows], np.array(table.angles[rows]), options.angle_sigma, session=session)
    return [_part(model, table, rows)]


def _images(table, rows, options: ReadOptions, session: str) -> list[TablePart]:
    from pincal.measurements.image import ImagePoints

    if options.target is None or (options.camera is None and options.image_size is None):
        raise DataError(f"{table.source}: image rows (u, v columns) need their target and the camera, or the image "
                        "size to estimate the camera: --data FILE:board=9x6x0.03,camera=CAMERA.yaml (or "
                        "target=POINTS.csv; size=WIDTHxHEIGHT instead of the camera)")
    if table.pixels.shape[1] != len(options.target):
        raise DataError(f"{table.source}: {table.pixels.shape[1]} image points per row (u, v columns) but the target "
                        f"has {len(options.target)} points")
    pixels = np.array(table.pixels[rows])
    intrinsics = options.intrinsics or ("free" if options.camera is None else "prior")
    if options.camera is None:
        from pincal.measurements.intrinsics import calibrate_camera

        start = calibrate_camera(options.target, pixels, *options.image_size, options.rational, session or "camera",
                                 table.source)
    else:
        from pincal.measurements.intrinsics import CameraStart

        camera = options.camera.as_rational() if options.rational and intrinsics != "fixed" else options.camera
        start = CameraStart(camera, f"camera file ({options.camera.name})")
    model = ImagePoints(table.joint_positions[rows], pixels, options.target, start.camera, options.mount,
                        options.pixel_sigma, session=session, intrinsics=intrinsics, prior_px=options.prior_px,
                        start=start)
    return [_part(model, table, rows)]


_BUILDERS = {
    "markers": _markers, "poses": _poses, "contacts": _contacts, "fixed points": _fixed_points,
    "ball bar": _ball_bar, "distances": _distances, "bearings": _bearings,
    "images": _images,
}
