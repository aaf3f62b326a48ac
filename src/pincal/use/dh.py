r"""The calibrated geometry as a Denavit-Hartenberg table, classic or modified, checked by forward kinematics.

Classic (distal) DH, frame ``i`` on link ``i`` with ``z_i`` along joint
``i + 1``'s axis:

.. math:: {}^{i-1}T_i = R_z(\theta_i + q_i)\, T_z(d_i)\, T_x(a_i)\, R_x(\alpha_i)

Modified (proximal, Craig) DH, frame ``i`` on joint ``i``'s axis; row ``i``
holds :math:`\alpha_{i-1}, a_{i-1}, \theta_i, d_i`:

.. math:: {}^{i-1}T_i = R_x(\alpha_{i-1})\, T_x(a_{i-1})\, R_z(\theta_i + q_i)\, T_z(d_i)

(for a prismatic joint ``q_i`` adds to ``d_i`` instead). The joint variable
is ``q_i = reading_i + encoder_offset_i`` (the calibrated URDF folds the
offsets into its origins; a DH table keeps them apart). The tool frame in
the URDF root frame is ``base * T_1 ... T_n * tool``: ``base`` places DH
frame 0 (``z_0`` along joint 1's axis, its origin the point of that axis
nearest the URDF root's origin, ``x_0`` the root's x made normal to it) and
``tool`` places the URDF tool frame in DH frame ``n`` (``z_n`` along the
last axis, through the point of it nearest the tool origin).

Every serial chain of revolute and prismatic joints has such a table. Where
two consecutive axes are parallel the common normal is not unique and is
taken through the previous frame's origin (``d = 0``). Where they are
*nearly* parallel, as calibrated parallel axes are, it is unique but far
away: ``d`` grows as the axes' offset over their angle (UR's own calibrated
tables hold ``d`` of hundreds of metres), and the table reproduces the model
only as well as doubles carry those large numbers. Each table is therefore
checked against the calibrated model by forward kinematics and refused if
it is off by more than 1e-9 m.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.use.calibrated import CalibratedRobot, frame_poses
from pincal.errors import RobotError
from pincal.transforms import log3_rows, se3

CONVENTIONS = ("classic", "modified")
#: The table must reproduce the calibrated tool frame to this [m] ...
POSITION_TOLERANCE = 1e-9
#: ... and its orientation to this [rad].
ORIENTATION_TOLERANCE = 1e-9
#: Configurations of the forward-kinematics check.
CHECK_CONFIGURATIONS = 200
_PARALLEL = 1e-12  # [rad] axes closer to parallel than this have no unique common normal
_MEET = 1e-12  # [m] axes closer than this meet: the normal's sign comes from the previous frame


@dataclass(frozen=True)
class DHRow:
    """One joint's row. Lengths [m], angles [rad].

    Attributes:
        joint: The chain joint's name.
        prismatic: True if the joint variable adds to ``d``, else to ``theta``.
        theta: Constant part of the angle about z (modified: ``theta_i``).
        d: Constant part of the offset along z (modified: ``d_i``).
        a: Length of the common normal (modified: ``a_{i-1}``).
        alpha: Twist about the common normal (modified: ``alpha_{i-1}``).
        encoder_offset: The calibrated encoder offset: ``q = reading + encoder_offset`` [rad] / [m].
    """

    joint: str
    prismatic: bool
    theta: float
    d: float
    a: float
    alpha: float
    encoder_offset: float


@dataclass(frozen=True)
class DHTable:
    """A DH table with its base and tool transforms.

    Attributes:
        convention: ``"classic"`` or ``"modified"``.
        rows: One row per chain joint, root to tool.
        base: DH frame 0 in the URDF root frame.
        tool: The URDF tool frame in DH frame n.
        check_position: Largest tool position difference from the calibrated model over the check [m].
        check_orientation: Largest orientation difference [rad].
    """

    convention: str
    rows: tuple[DHRow, ...]
    base: pin.SE3
    tool: pin.SE3
    check_position: float = float("nan")
    check_orientation: float = float("nan")

    def forward(self, readings: np.ndarray) -> np.ndarray:
        """(N, 4, 4) tool frame in the URDF root frame at (N, n) joint readings, from the table alone."""
        readings = np.atleast_2d(np.asarray(readings, dtype=float))
        out = np.broadcast_to(self.base.homogeneous, (len(readings), 4, 4)).copy()
        for k, row in enumerate(self.rows):
            q = readings[:, k] + row.encoder_offset
            theta = np.full(len(q), row.theta) if row.prismatic else row.theta + q
            d = row.d + q if row.prismatic else np.full(len(q), row.d)
            a, alpha = np.full(len(q), row.a), np.full(len(q), row.alpha)
            if self.convention == "classic":
                link = _rot_z(theta) @ _trans_z(d) @ _trans_x(a) @ _rot_x(alpha)
            else:
                link = _rot_x(alpha) @ _trans_x(a) @ _rot_z(theta) @ _trans_z(d)
            out = out @ link
        return out @ self.tool.homogeneous


def dh_table(calibrated: CalibratedRobot, convention: str, rng: np.random.Generator | None = None) -> DHTable:
    """The calibrated geometry in ``convention``, checked against the calibrated model by forward kinematics.

    Args:
        calibrated: The calibrated robot (its joint correction, if any, is not in a DH table).
        convention: ``"classic"`` or ``"modified"``.
        rng: Generator of the check's configurations (default: seeded, reproducible).

    Raises:
        RobotError: The table would not reproduce the calibrated model to
            1e-9 m / 1e-9 rad, with the nearly parallel axes that cause it.
    """
    if convention not in CONVENTIONS:
        raise ValueError(f"convention must be one of {CONVENTIONS}, not {convention!r}")
    lines, tool = _axis_lines(calibrated)
    build = _classic if convention == "classic" else _modified
    frames = build(lines, tool)
    table = _table(convention, calibrated, frames, tool)
    return _checked(table, calibrated, lines, rng or np.random.default_rng(0))


@dataclass(frozen=True)
class _Line:
    """A joint axis at zero model angles, in the URDF root frame: a point [m] and a unit direction."""

    point: np.ndarray
    direction: np.ndarray


@dataclass(frozen=True)
class _Frame:
    """A DH frame in the URDF root frame: origin [m], x and z axes."""

    origin: np.ndarray
    x: np.ndarray
    z: np.ndarray

    def placement(self) -> pin.SE3:
        return se3(np.column_stack([self.x, np.cross(self.z, self.x), self.z]), self.origin)


def _axis_lines(calibrated: CalibratedRobot) -> tuple[list[_Line], pin.SE3]:
    """Every joint axis and the tool frame at zero model angles of the calibrated geometry (offsets apart)."""
    robot = calibrated.robot
    model = pin.Model(robot.chain_model)
    for joint, placement in zip(robot.chain, calibrated.geometric_placements()):
        model.jointPlacements[joint.index] = placement
    data = model.createData()
    pin.forwardKinematics(model, data, robot.configuration(np.zeros((1, robot.n_joints)))[0])
    lines = [_Line(data.oMi[j.index].translation.copy(), data.oMi[j.index].rotation @ j.axis) for j in robot.chain]
    return lines, pin.updateFramePlacement(model, data, robot.tool_frame_id).copy()


def _classic(lines: list[_Line], tool: pin.SE3) -> list[_Frame]:
    """Frames 0..n of classic DH: frame i on joint i+1's axis, x along the normal from axis i."""
    frames = [_first_frame(lines[0])]
    for k in range(1, len(lines)):
        previous = frames[-1]
        _, origin, x = _common_normal(lines[k - 1], lines[k], previous.origin, previous.x)
        frames.append(_Frame(origin, x, lines[k].direction))
    frames.append(_last_frame(lines[-1], tool))
    return frames


def _modified(lines: list[_Line], tool: pin.SE3) -> list[_Frame]:
    """Frames 0..n of modified DH: frame i on joint i's axis, x along the normal to axis i+1."""
    frames = [_first_frame(lines[0])]
    start = frames[0].origin  # where the previous normal meets this axis
    for k in range(len(lines) - 1):
        foot, start, x = _common_normal(lines[k], lines[k + 1], start, frames[-1].x)
        frames.append(_Frame(foot, x, lines[k].direction))
    frames.append(_last_frame(lines[-1], tool))
    return frames


def _first_frame(line: _Line) -> _Frame:
    """Frame 0: z along joint 1's axis, origin its point nearest the root origin, x the root's x made normal."""
    origin = _nearest_point(line, np.zeros(3))
    return _Frame(origin, _normal_part(np.eye(3), line.direction), line.direction)


def _last_frame(line: _Line, tool: pin.SE3) -> _Frame:
    """Frame n: z along the last axis, origin its point nearest the tool origin, x the tool's x made normal."""
    return _Frame(_nearest_point(line, tool.translation), _normal_part(tool.rotation.T, line.direction), line.direction)


def _common_normal(first: _Line, second: _Line, reference: np.ndarray, previous_x: np.ndarray):
    """Feet of the common normal on ``first`` and ``second``, and its unit direction (first -> second).

    Parallel axes: the normal through ``reference`` (a point of ``first``).
    Axes that meet: the cross product, pointed like ``previous_x``.
    """
    u, v = first.direction, second.direction
    cross = np.cross(u, v)
    if np.linalg.norm(cross) < _PARALLEL:
        foot_first = reference
        foot_second = _nearest_point(second, reference)
        offset = foot_second - foot_first
        if np.linalg.norm(offset) > _MEET:
            return foot_first, foot_second, offset / np.linalg.norm(offset)
        return foot_first, foot_second, _normal_part(previous_x[None], u)
    w = first.point - second.point
    b = u @ v
    sine2 = cross @ cross  # = 1 - b^2, without its cancellation for nearly parallel axes
    s = (b * (v @ w) - u @ w) / sine2
    t = (v @ w - b * (u @ w)) / sine2
    foot_first, foot_second = first.point + s * u, second.point + t * v
    normal = cross / np.linalg.norm(cross)
    offset = (foot_second - foot_first) @ normal
    sign = np.sign(offset) if abs(offset) > _MEET else (np.sign(normal @ previous_x) or 1.0)
    return foot_first, foot_second, sign * normal


def _nearest_point(line: _Line, point: np.ndarray) -> np.ndarray:
    return line.point + ((point - line.point) @ line.direction) * line.direction


def _normal_part(candidates: np.ndarray, z: np.ndarray) -> np.ndarray:
    """The first of the candidate vectors (rows) made normal to ``z`` that is not (nearly) along it, unit."""
    for candidate in candidates:
        x = candidate - (candidate @ z) * z
        if np.linalg.norm(x) > 0.5:
            return x / np.linalg.norm(x)
    raise AssertionError("of two orthogonal axes, one is always far from z")


def _table(convention: str, calibrated: CalibratedRobot, frames: list[_Frame], tool: pin.SE3) -> DHTable:
    rows = []
    for k, joint in enumerate(calibrated.robot.chain):
        before, after = frames[k], frames[k + 1]
        step = after.origin - before.origin
        if convention == "classic":
            theta, d, a = _angle(before.x, after.x, before.z), float(step @ before.z), float(step @ after.x)
            alpha = _angle(before.z, after.z, after.x)
        else:
            alpha, a = _angle(before.z, after.z, before.x), float(step @ before.x)
            theta, d = _angle(before.x, after.x, after.z), float(step @ after.z)
        rows.append(DHRow(joint.name, joint.prismatic, theta, d, a, alpha, float(calibrated.encoder_offsets[k])))
    return DHTable(convention, tuple(rows), frames[0].placement(), frames[-1].placement().inverse() * tool)


def _angle(start: np.ndarray, end: np.ndarray, about: np.ndarray) -> float:
    """The angle from ``start`` to ``end`` about ``about`` (all normal to it) [rad]."""
    return float(np.arctan2(np.cross(start, end) @ about, start @ end))


def _checked(table: DHTable, calibrated: CalibratedRobot, lines: list[_Line], rng: np.random.Generator) -> DHTable:
    """The table with its check figures, or RobotError if it misses the calibrated model."""
    from dataclasses import replace

    robot = calibrated.robot
    readings = robot.random_joint_positions(CHECK_CONFIGURATIONS, rng)
    reference = frame_poses(robot, calibrated.chain_model(), readings)
    mine = table.forward(readings)
    position = float(np.max(np.linalg.norm(mine[:, :3, 3] - reference[:, :3, 3], axis=1)))
    relative = np.swapaxes(reference[:, :3, :3], 1, 2) @ mine[:, :3, :3]
    orientation = float(np.max(np.linalg.norm(log3_rows(relative), axis=1)))
    if position > POSITION_TOLERANCE or orientation > ORIENTATION_TOLERANCE:
        raise RobotError(f"the calibrated chain cannot be written as {table.convention} DH to "
                         f"{POSITION_TOLERANCE:g} m: {_why(lines, robot)}; the table would be off by "
                         f"{position:.3g} m, {orientation:.3g} rad (use the calibrated URDF, or the Hayati "
                         "parameters of the parameter file)")
    return replace(table, check_position=position, check_orientation=orientation)


def _why(lines: list[_Line], robot) -> str:
    """The consecutive axes whose common normal lies farthest from the joints, with their angle."""
    far, pair, angle = 0.0, (0, 1), 0.0
    for k in range(len(lines) - 1):
        u, v = lines[k].direction, lines[k + 1].direction
        cross = np.cross(u, v)
        if np.linalg.norm(cross) < _PARALLEL:
            continue
        w = lines[k].point - lines[k + 1].point
        distance = abs(((u @ v) * (v @ w) - u @ w) / (cross @ cross))
        if distance > far:
            far, pair, angle = distance, (k, k + 1), float(np.arctan2(np.linalg.norm(cross), abs(u @ v)))
    first, second = (robot.chain[k].name for k in pair)
    return (f"the axes of '{first}' and '{second}' are {angle:.3g} rad from parallel, so their common normal lies "
            f"{far:.3g} m away, beyond what doubles carry")


def _rot_z(angle: np.ndarray) -> np.ndarray:
    out = np.zeros((len(angle), 4, 4))
    c, s = np.cos(angle), np.sin(angle)
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1] = c, -s, s, c
    out[:, 2, 2] = out[:, 3, 3] = 1.0
    return out


def _rot_x(angle: np.ndarray) -> np.ndarray:
    out = np.zeros((len(angle), 4, 4))
    c, s = np.cos(angle), np.sin(angle)
    out[:, 1, 1], out[:, 1, 2], out[:, 2, 1], out[:, 2, 2] = c, -s, s, c
    out[:, 0, 0] = out[:, 3, 3] = 1.0
    return out


def _trans_z(length: np.ndarray) -> np.ndarray:
    out = np.broadcast_to(np.eye(4), (len(length), 4, 4)).copy()
    out[:, 2, 3] = length
    return out


def _trans_x(length: np.ndarray) -> np.ndarray:
    out = np.broadcast_to(np.eye(4), (len(length), 4, 4)).copy()
    out[:, 0, 3] = length
    return out
