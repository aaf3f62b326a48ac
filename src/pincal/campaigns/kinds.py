"""Simulated campaigns of the kinds beyond one tracker session: sessions, fixtures, ball bars, several frames.

Each function measures a :class:`~pincal.campaigns.simulate.Truth` (a perturbed robot)
the way the instrument would, with Gaussian noise, and returns the
measurement models (named by session) that :func:`pincal.calibrate` takes.
Configurations that must put the tool point at a place (a socket, a sphere
about a ball-bar pivot) come from inverse kinematics on the true robot.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.measurements import BallBar, DistanceMeasurements, FixedPoints, PoseMeasurements, PositionMeasurements
from pincal.model.reach import reach
from pincal.campaigns.simulate import Truth, free_joint_positions
from pincal.transforms import se3


def session_truths(truth: Truth, n_sessions: int, rng: np.random.Generator, remounted: bool = False) -> list[Truth]:
    """The truth as seen by ``n_sessions`` instrument placements (the first is ``truth``'s own).

    Each further session puts the instrument elsewhere (2.5 m away, any
    orientation); with ``remounted`` its markers and measured frame are
    mounted anew (new points on the tool, a new camera mount).
    """
    out = [truth]
    for _ in range(n_sessions - 1):
        direction = rng.normal(size=3)
        base = se3(pin.exp3(rng.uniform(-np.pi, np.pi, 3)), 2.5 * direction / np.linalg.norm(direction))
        session = replace(truth, base=base)
        if remounted:
            points = rng.uniform(-0.08, 0.08, truth.tool_points.shape) + np.array([0.0, 0.0, 0.06])
            frame = se3(pin.exp3(rng.uniform(-np.pi, np.pi, 3)), rng.uniform(-0.08, 0.08, 3))
            session = replace(session, tool_points=points, tool_placement=frame)
        out.append(session)
    return out


def simulate_sessions(
    truths: list[Truth], n_rows: int, noise: float, rng: np.random.Generator, names=None, collision=None
) -> list[PositionMeasurements]:
    """Marker positions in each session's measurement frame, ``n_rows`` random configurations each."""
    names = names or [f"s{k + 1}" for k in range(len(truths))]
    out = []
    for truth, name in zip(truths, names):
        q = free_joint_positions(truth.robot, n_rows, rng, 0.05, collision)
        out.append(PositionMeasurements(q, truth.measure(q, noise, rng), max(noise, 1e-9), session=name))
    return out


def simulate_frames(
    truth: Truth, n_rows: int, placements: list[pin.SE3], noise: float, rotation_noise: float, rng, collision=None
) -> PoseMeasurements:
    """Rows of several measured frames on the tool (``placements``: each frame in the tool frame)."""
    q = free_joint_positions(truth.robot, n_rows, rng, 0.05, collision)
    measured = [replace(truth, tool_placement=x).measure_poses(q, noise, rotation_noise, rng) for x in placements]
    positions = np.stack([p for p, _ in measured], axis=1)
    rotations = np.stack([r for _, r in measured], axis=1)
    lever = noise / rotation_noise if noise > 0 and rotation_noise > 0 else 0.1
    return PoseMeasurements(q, positions, rotations, max(noise, 1e-9), lever)


@dataclass(frozen=True)
class Fixture:
    """A rigid fixture of named sockets, and where it was put in each session.

    Attributes:
        sockets: Name -> (3,) socket centre in the fixture frame [m].
        placements: The fixture frame in the URDF root frame, one per session.
    """

    sockets: dict[str, np.ndarray]
    placements: tuple[pin.SE3, ...]

    def socket_in_root(self, name: str, session: int) -> np.ndarray:
        return self.placements[session].act(self.sockets[name])


def two_socket_fixture(truth: Truth, rng: np.random.Generator, spacing: float = 0.05, placements: int = 6) -> Fixture:
    """Sockets ``A`` and ``B`` ``spacing`` apart, put at ``placements`` places spread over the workspace.

    Each placement turns the fixture any way that leaves both sockets within
    the ball's reach (inverse kinematics on the truth finds both).
    """
    sockets = {"A": np.array([-spacing / 2, 0.0, 0.0]), "B": np.array([spacing / 2, 0.0, 0.0])}
    model, frames = truth.chain_model(), []
    for centre in _reachable_places(truth, 4 * placements, rng):
        frame = se3(pin.exp3(rng.uniform(-np.pi, np.pi, 3)), centre)
        if all(any(_reach_or_none(truth, model, frame.act(s), rng) is not None for _ in range(20))
               for s in sockets.values()):
            frames.append(frame)
        if len(frames) == placements:
            return Fixture(sockets, tuple(frames))
    raise RuntimeError(f"found {len(frames)} of {placements} fixture placements whose sockets the tool reaches")


def simulate_fixture(
    truth: Truth, fixture: Fixture, rows_per_socket: int, noise: float, rng: np.random.Generator, names=None,
    collision=None,
) -> list[FixedPoints]:
    """The tool ball put in each socket at each placement, from many sides (inverse kinematics on the truth).

    ``noise`` [m] is the seating repeatability, per coordinate: the ball's
    centre sits that far (Gaussian) from the socket's. Each placement is a
    session; its measurement frame is the fixture's, so the session's true
    base is the fixture placement's inverse.
    """
    names = names or [f"p{k + 1}" for k in range(len(fixture.placements))]
    model, out = truth.chain_model(), []
    for k, name in enumerate(names):
        rows, labels = [], []
        for socket in fixture.sockets:
            for target in _seated(fixture.socket_in_root(socket, k), rows_per_socket, noise, rng):
                rows.append(_reach_from_random(truth, model, target, rng, collision))
                labels.append(socket)
        out.append(FixedPoints(np.array(rows), tuple(labels), max(noise, 1e-9), session=name))
    return out


def simulate_ball_bar(
    truth: Truth, pivots: dict[str, np.ndarray], rows_per_pivot: int, length: float, noise: float,
    rng: np.random.Generator, session: str = "", travel: float = 1e-3, collision=None,
) -> BallBar:
    """Ball-bar lengths from pivots (name -> (3,) in the URDF root frame) to the tool ball.

    Each row puts the tool ball ``length`` (give or take ``travel``) from
    its pivot, in a random direction above it, by inverse kinematics; the
    measured length is the true one plus Gaussian ``noise`` [m].
    """
    model, rows, labels, lengths = truth.chain_model(), [], [], []
    for name, pivot in pivots.items():
        while sum(label == name for label in labels) < rows_per_pivot:
            direction = rng.normal(size=3)
            direction[2] = abs(direction[2])
            target = pivot + (length + rng.uniform(-travel, travel)) * direction / np.linalg.norm(direction)
            q = _reach_or_none(truth, model, target, rng, collision)
            if q is None:
                continue
            rows.append(q)
            labels.append(name)
            lengths.append(np.linalg.norm(_tool_point(truth, q) - pivot) + rng.normal(0.0, noise))
    return BallBar(np.array(rows), tuple(labels), np.array(lengths), max(noise, 1e-9), session=session)


def simulate_reference_points(
    truth: Truth, points: dict[str, np.ndarray], rows_per_point: int, noise: float, rng, session: str = "",
    collision=None,
) -> FixedPoints:
    """The tool ball seated in reference sockets (name -> (3,) in the URDF root frame)."""
    model, rows, labels = truth.chain_model(), [], []
    for name, place in points.items():
        for target in _seated(place, rows_per_point, noise, rng):
            rows.append(_reach_from_random(truth, model, target, rng, collision))
            labels.append(name)
    return FixedPoints(np.array(rows), tuple(labels), max(noise, 1e-9), session=session)


def simulate_pairs(truth: Truth, n_pairs: int, noise: float, rng, session: str = "", collision=None) -> DistanceMeasurements:
    """Distances between the tool point at two random configurations (a gauge between two rows)."""
    a = free_joint_positions(truth.robot, n_pairs, rng, 0.05, collision)
    b = free_joint_positions(truth.robot, n_pairs, rng, 0.05, collision)
    lengths = np.linalg.norm(_tool_points(truth, a) - _tool_points(truth, b), axis=1) + rng.normal(0.0, noise, n_pairs)
    return DistanceMeasurements(a, b, lengths, max(noise, 1e-9), session=session)


def reachable_points(truth: Truth, count: int, rng: np.random.Generator) -> np.ndarray:
    """(count, 3) places the tool point reaches comfortably (URDF root frame) [m]."""
    return np.array(_reachable_places(truth, count, rng))


def _reachable_places(truth: Truth, count: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Places reached from many sides and spread over the workspace (as one would put a fixture).

    Tool points of random configurations well inside the limits, the
    ``count`` farthest from each other chosen among 50 per place.
    """
    pool = _tool_points(truth, truth.robot.random_joint_positions(50 * count, rng, 0.25))
    chosen = [int(rng.integers(len(pool)))]
    distance = np.linalg.norm(pool - pool[chosen[0]], axis=1)
    while len(chosen) < count:
        chosen.append(int(np.argmax(distance)))
        distance = np.minimum(distance, np.linalg.norm(pool - pool[chosen[-1]], axis=1))
    return list(pool[chosen])


def _seated(place: np.ndarray, count: int, noise: float, rng) -> np.ndarray:
    return place + rng.normal(0.0, noise, (count, 3))


def _reach_from_random(truth: Truth, model: pin.Model, target, rng, collision=None, tries: int = 500) -> np.ndarray:
    for _ in range(tries):
        q = _reach_or_none(truth, model, target, rng, collision)
        if q is not None:
            return q
    raise RuntimeError(f"no configuration reaches {target} from {tries} random starts")


def _reach_or_none(truth: Truth, model: pin.Model, target, rng, collision=None) -> np.ndarray | None:
    """Readings that put marker 1 of the truth at ``target`` (root frame), from a random start; None if they fail."""
    start = truth.robot.random_joint_positions(1, rng, 0.05)[0]
    q = reach(truth.robot, model, truth.tool_points[0], target, start)
    if q is None or (collision is not None and not collision.is_free(q[None])[0]):
        return None
    return q


def _tool_point(truth: Truth, q: np.ndarray) -> np.ndarray:
    return _tool_points(truth, q[None])[0]


def _tool_points(truth: Truth, q: np.ndarray) -> np.ndarray:
    """(N, 3) marker 1 of the truth in the URDF root frame [m]."""
    return (truth.measure(q)[:, 0] - truth.base.translation) @ truth.base.rotation


def simulated_campaign(
    truth: Truth, instrument: str, n_rows: int, noise: float, rng: np.random.Generator, sessions: int = 1,
    remounted: bool = False, frames: int = 1, rotation_noise: float = 1e-3, spacing: float = 0.05,
    length: float = 0.3, collision=None, board=None,
) -> list:
    """The measurement models of a simulated campaign with ``instrument`` (see :data:`pincal.campaigns.simulate.INSTRUMENTS`).

    ``n_rows`` is per session (tracker, mocap, camera, theodolite station, fixture: half per
    socket), per pivot (ball bar, with 8 more rows seating the tool ball in
    each pivot's socket) or the number of pairs (gauge). ``board``: the
    :class:`~pincal.io.boards.Board` of the wrist camera and tool-board
    campaigns (default 9x6x0.03 and 8x5x0.03), whose views then keep its
    outer squares in the image (as rendering for detection needs).
    """
    names = [f"s{k + 1}" for k in range(sessions)] if sessions > 1 else [""]
    if instrument in ("tracker", "mocap"):
        return simulate_sessions(session_truths(truth, sessions, rng, remounted), n_rows, noise, rng, names, collision)
    if instrument == "camera":
        out = []
        for session, name in zip(session_truths(truth, sessions, rng, remounted), names):
            placements = [session.tool_placement] + [
                se3(pin.exp3(rng.uniform(-np.pi, np.pi, 3)), rng.uniform(-0.08, 0.08, 3)) for _ in range(frames - 1)
            ]
            out.append(replace(simulate_frames(session, n_rows, placements, noise, rotation_noise, rng, collision),
                               session=name))
        return out
    if instrument == "fixture":
        fixture = two_socket_fixture(truth, rng, spacing, max(sessions, 1))
        names = [f"p{k + 1}" for k in range(len(fixture.placements))]
        return simulate_fixture(truth, fixture, max(n_rows // 2, 2), noise, rng, names, collision)
    if instrument == "ballbar":
        pivots = {f"P{k + 1}": place for k, place in enumerate(reachable_points(truth, 3, rng))}
        bar = simulate_ball_bar(truth, pivots, n_rows, length, noise, rng, collision=collision)
        return [bar, simulate_reference_points(truth, pivots, 8, noise, rng, collision=collision)]
    if instrument == "gauge":
        return [simulate_pairs(truth, n_rows, noise, rng, collision=collision)]
    if instrument == "cameras":  # noise [px]; fixed cameras watching a marker body on the tool
        from pincal.campaigns.cameras import CELL_CAMERA, fixed_camera_truths, marker_body, simulate_fixed_cameras

        layout = marker_body(rng)
        names = [f"cam{k + 1}" for k in range(sessions)] if sessions > 1 else [""]
        return simulate_fixed_cameras(fixed_camera_truths(truth, sessions, rng, layout), layout, CELL_CAMERA, n_rows,
                                      noise, rng, names, collision)
    if instrument in ("wrist-camera", "tool-board"):  # noise [px]; a camera and a board, one on the tool
        from pincal.campaigns.cameras import board_campaign

        return [model for model, _ in board_campaign(truth, instrument, n_rows, noise, rng, sessions, board,
                                                     collision)]
    if instrument == "theodolite":  # noise [rad]; the tool carries a scale bar of ``length`` (markers 2 and 3)
        from pincal.campaigns.theodolites import scale_bar_truth, simulate_bearings, station_truths

        stations = station_truths(scale_bar_truth(truth, length, truth.tool_points.shape[0] - 1, rng), sessions, rng)
        return simulate_bearings(stations, n_rows, noise, rng, names, collision)
    raise ValueError(f"unknown instrument {instrument!r}")
