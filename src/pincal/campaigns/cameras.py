"""Simulated camera campaigns: fixed cameras watching a marker body or a board on the tool, a wrist camera over a board.

Pixels are the true points projected by the camera model plus Gaussian
noise; rows are kept where every target point (or every point of
``outline``: a board's outer squares, for rendered images) is in front of
the camera and inside the image (occlusion by the robot is not simulated).
The configurations of board views come from inverse kinematics of chosen
views on the true robot. :mod:`pincal.campaigns.image_campaign` renders them.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin

from pincal.measurements.camera import CameraModel
from pincal.measurements.image import ImagePoints
from pincal.campaigns.simulate import Truth
from pincal.transforms import se3

#: A machine-vision camera watching the cell: 1920 x 1200 px, 16 mm lens on 5.86 um pixels.
CELL_CAMERA = CameraModel(1700.0, 1700.0, 959.5, 599.5, (-0.12, 0.08, 2e-4, -1e-4, 0.0), 1920, 1200, "cell")
#: A wrist camera: 1280 x 1024 px, a wide lens with strong barrel distortion.
WRIST_CAMERA = CameraModel(900.0, 905.0, 641.0, 509.0, (-0.25, 0.1, 1e-4, 2e-4, -0.02), 1280, 1024, "wrist")


def marker_body(rng: np.random.Generator, count: int = 8, size: float = 0.12) -> np.ndarray:
    """(count, 3) points of a rigid marker body [m]: spread over a ``size`` cube, not in one plane."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)[:count] * size / 2
    return corners + rng.uniform(-0.1 * size, 0.1 * size, corners.shape)


def looking_at(eye: np.ndarray, target: np.ndarray, roll: float = 0.0) -> pin.SE3:
    """A camera frame at ``eye`` with ``z`` toward ``target``, ``y`` down (world ``z`` up), turned by ``roll``."""
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    if np.linalg.norm(right) < 1e-6:
        right = np.cross(forward, [1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    rotation = np.column_stack([right, np.cross(forward, right), forward]) @ pin.exp3(np.array([0.0, 0.0, roll]))
    return se3(rotation, eye)


def fixed_camera_truths(truth: Truth, n_cameras: int, rng: np.random.Generator, layout: np.ndarray,
                        distance: float = 1.6) -> list[Truth]:
    """Cameras around the workspace looking at its middle (bases: root in each camera), the body on the tool."""
    centre = _workspace_centre(truth, rng)
    out, start = [], rng.uniform(0.0, 2.0 * np.pi)
    for k in range(n_cameras):
        azimuth = start + 2.0 * np.pi * k / max(n_cameras, 4)
        eye = centre + distance * np.array([np.cos(azimuth), np.sin(azimuth), 0.4])
        out.append(replace(truth, base=looking_at(eye, centre, rng.uniform(-0.3, 0.3)).inverse()))
    return out


def simulate_fixed_cameras(truths: list[Truth], layout: np.ndarray, camera: CameraModel, n_rows: int, noise: float,
                           rng: np.random.Generator, names=None, collision=None) -> list[ImagePoints]:
    """``n_rows`` images per camera of the marker body (its frame: each truth's ``tool_placement``)."""
    names = names or [f"cam{k + 1}" for k in range(len(truths))]
    out = []
    for truth, name in zip(truths, names):
        rows, pixels = [], []
        for _ in range(200):
            q = truth.robot.random_joint_positions(4 * n_rows, rng, 0.05)
            positions, rotations = truth.measure_poses(q)
            points = np.einsum("nab,jb->nja", rotations, layout) + positions[:, None]
            seen = _visible(camera, points)
            if collision is not None:
                seen &= collision.is_free(q)
            rows += list(q[seen])
            pixels += list(camera.project(points[seen]))
            if len(rows) >= n_rows:
                break
        if len(rows) < n_rows:
            raise RuntimeError(f"camera {name} sees the whole target in {len(rows)} of {n_rows} rows")
        measured = np.array(pixels[:n_rows]) + rng.normal(0.0, noise, (n_rows, len(layout), 2))
        out.append(ImagePoints(np.array(rows[:n_rows]), measured, layout, camera, "fixed", max(noise, 1e-9), name))
    return out


def board_truth(truth: Truth, rng: np.random.Generator, height: float = 0.0) -> Truth:
    """The truth with a board lying (tilted up to 15 degrees) in front of the robot and a camera on the tool.

    The board lies at ``height`` [m] in the URDF root frame, half the arm's
    reach from its base, in any direction. The base is the URDF root in the
    board frame; the tool placement is the camera in the tool frame (looking
    along the tool's ``z``, a few centimetres off its axis).
    """
    azimuth = rng.uniform(-np.pi, np.pi)
    centre = np.array([np.cos(azimuth), np.sin(azimuth), 0.0]) * 0.5 * _reach(truth, rng) + [0.0, 0.0, height]
    tilt = rng.normal(size=3) * np.array([1.0, 1.0, 0.0])
    tilt *= rng.uniform(0.0, np.radians(15)) / max(np.linalg.norm(tilt), 1e-12)
    board = se3(pin.exp3(tilt) @ pin.exp3(np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)])), centre)
    camera = se3(pin.exp3(rng.normal(0.0, 0.05, 3)), np.array([0.05, 0.0, 0.03]) + rng.normal(0.0, 0.005, 3))
    return replace(truth, base=board.inverse(), tool_placement=camera)


def simulate_wrist_camera(truth: Truth, layout: np.ndarray, camera: CameraModel, n_rows: int, noise: float,
                          rng: np.random.Generator, session: str = "", tries: int = 40, collision=None,
                          outline: np.ndarray | None = None) -> ImagePoints:
    """``n_rows`` images of the board from views 0.3-0.55 m away, mostly within 35 degrees of its normal
    (a draw beyond 60 degrees, or from behind the board, is left out)."""
    board = truth.base.inverse()
    model = truth.chain_model()
    outline = layout if outline is None else outline
    rows, pixels = [], []
    for _ in range(tries * n_rows):
        direction = pin.exp3(rng.normal(size=3) * np.array([1.0, 1.0, 0.0]) * np.radians(20)) @ [0.0, 0.0, 1.0]
        eye = board.act(direction * rng.uniform(0.3, 0.55))
        aim = board.act(np.append(rng.uniform(-0.03, 0.03, 2), 0.0))
        view = looking_at(eye, aim, rng.uniform(-np.pi, np.pi))
        q = reach_pose(truth, model, view * truth.tool_placement.inverse(), rng)
        if q is None or (collision is not None and not collision.is_free(q[None])[0]):
            continue
        positions, rotations = truth.measure_poses(q[None])
        points = np.einsum("nba,njb->nja", rotations, layout[None] - positions[:, None])
        seen = np.einsum("nba,njb->nja", rotations, outline[None] - positions[:, None])
        if _visible(camera, seen)[0] and _facing(rotations[0].T, -rotations[0].T @ positions[0]):
            rows.append(q)
            pixels.append(camera.project(points[0]))
        if len(rows) == n_rows:
            measured = np.array(pixels) + rng.normal(0.0, noise, (n_rows, len(layout), 2))
            return ImagePoints(np.array(rows), measured, layout, camera, "wrist", max(noise, 1e-9), session)
    raise RuntimeError(f"found {len(rows)} of {n_rows} configurations from which the wrist camera sees the board")


def board_on_tool_truth(truth: Truth, rng: np.random.Generator, distance: float = 1.3) -> Truth:
    """The truth with a board on the tool (its face along the tool's ``z``, 6 cm out) and a camera watching.

    The camera stands ``distance`` from the middle of the workspace, looking
    at it from a random side and a little above; the base is the URDF root
    in the camera frame, the tool placement the board in the tool frame.
    """
    board = se3(pin.exp3(rng.normal(0.0, 0.05, 3)), np.array([0.0, 0.0, 0.06]) + rng.normal(0.0, 0.005, 3))
    centre = _workspace_centre(truth, rng)
    azimuth = rng.uniform(0.0, 2.0 * np.pi)
    eye = centre + distance * np.array([np.cos(azimuth), np.sin(azimuth), 0.5]) / np.linalg.norm([1.0, 0.5])
    camera = looking_at(eye, centre, rng.uniform(-0.3, 0.3))
    return replace(truth, base=camera.inverse(), tool_placement=board)


def simulate_tool_board(truth: Truth, layout: np.ndarray, camera: CameraModel, n_rows: int, noise: float,
                        rng: np.random.Generator, session: str = "", tries: int = 60, collision=None,
                        outline: np.ndarray | None = None) -> ImagePoints:
    """``n_rows`` images of the board on the tool, spread over the image, facing the camera within 35 degrees.

    ``truth`` is a :func:`board_on_tool_truth` (base: the root in the camera frame). The board's
    centre is within 0.2 m of the workspace's middle in depth, and anywhere over 60 % of the view across.
    """
    in_root = truth.base.inverse()  # the camera in the root frame
    reach = np.linalg.norm(_workspace_centre(truth, rng) - in_root.translation)
    view = np.array([(camera.width or 2 * camera.cx) / (2 * camera.fx),
                     (camera.height or 2 * camera.cy) / (2 * camera.fy)])  # half the field of view, x/z and y/z
    model = truth.chain_model()
    outline = layout if outline is None else outline
    rows, pixels = [], []
    for _ in range(tries * n_rows):
        depth = reach + rng.uniform(-0.2, 0.2)
        centre = in_root.act(np.append(rng.uniform(-0.6, 0.6, 2) * view * depth, depth))
        toward = in_root.translation - centre
        facing = pin.exp3(rng.normal(size=3) * np.radians(20)) @ (toward / np.linalg.norm(toward))
        board = looking_at(centre, centre + facing, rng.uniform(-np.pi, np.pi))  # its z toward the camera
        q = reach_pose(truth, model, board * truth.tool_placement.inverse(), rng)
        if q is None or (collision is not None and not collision.is_free(q[None])[0]):
            continue
        positions, rotations = truth.measure_poses(q[None])
        points = np.einsum("nab,jb->nja", rotations, layout) + positions[:, None]
        seen = np.einsum("nab,jb->nja", rotations, outline) + positions[:, None]
        if _visible(camera, seen)[0] and _facing(rotations[0], positions[0]):
            rows.append(q)
            pixels.append(camera.project(points[0]))
        if len(rows) == n_rows:
            measured = np.array(pixels) + rng.normal(0.0, noise, (n_rows, len(layout), 2))
            return ImagePoints(np.array(rows), measured, layout, camera, "fixed", max(noise, 1e-9), session)
    raise RuntimeError(f"found {len(rows)} of {n_rows} configurations that show the board on the tool to the camera")


def _facing(rotation: np.ndarray, position: np.ndarray, most: float = np.radians(60)) -> bool:
    """Whether a board (in the camera frame) shows its printed face to the camera, within ``most`` of head-on."""
    toward = -position / np.linalg.norm(position)
    return float(rotation[:, 2] @ toward) > np.cos(most)


def board_campaign(truth: Truth, instrument: str, n_rows: int, noise: float, rng: np.random.Generator,
                   sessions: int = 1, board=None, collision=None) -> list[tuple[ImagePoints, Truth]]:
    """A wrist camera over a board (``wrist-camera``) or fixed cameras watching one on the tool (``tool-board``).

    Each model with the truth it was measured on (its base: the session's
    board or camera placement). ``board`` (a :class:`~pincal.io.boards.Board`)
    keeps its outer squares in view, as rendered images need; by default the
    wrist camera's views keep a 9x6x0.03 checkerboard's corners in view and
    the tool carries an 8x5x0.03 one. ``tool-board``: ``sessions`` cameras
    (sessions ``cam1``, ...), each placed anew, all watching the same board.
    """
    from pincal.io.boards import parse_board

    chosen = board or parse_board("9x6x0.03" if instrument == "wrist-camera" else "8x5x0.03")
    outline = None if board is None else board_outline(board)
    if instrument == "wrist-camera":
        placed = board_truth(truth, rng)
        return [(simulate_wrist_camera(placed, chosen.layout(), WRIST_CAMERA, n_rows, noise, rng, collision=collision,
                                       outline=outline), placed)]
    names = [f"cam{k + 1}" for k in range(sessions)] if sessions > 1 else [""]
    out, mounted = [], board_on_tool_truth(truth, rng)
    for name in names:
        placed = replace(board_on_tool_truth(truth, rng), tool_placement=mounted.tool_placement) if out else mounted
        out.append((simulate_tool_board(placed, chosen.layout(), CELL_CAMERA, n_rows, noise, rng, name,
                                        collision=collision, outline=outline), placed))
    return out


def board_outline(board) -> np.ndarray:
    """(4, 3) the corners of a board's squares in its frame [m]: what must be in the image to detect it."""
    across, down = board.squares
    half = np.array([across, down]) * board.square / 2
    return np.array([[-half[0], -half[1], 0.0], [half[0], -half[1], 0.0], [half[0], half[1], 0.0],
                     [-half[0], half[1], 0.0]])


def reach_pose(truth: Truth, model: pin.Model, target: pin.SE3, rng: np.random.Generator,
               iterations: int = 60) -> np.ndarray | None:
    """Readings that put the tool frame at ``target`` (URDF root frame) on the true robot, or None.

    Damped least squares on the tool frame's local 6D error from a random start inside the limits.
    """
    robot = truth.robot
    lower, upper = np.array([j.lower for j in robot.chain]), np.array([j.upper for j in robot.chain])
    data = model.createData()
    q = robot.random_joint_positions(1, rng, 0.1)[0]
    for _ in range(iterations):
        configuration = robot.configuration(q[None])[0] if any(j.continuous for j in robot.chain) else q
        pin.framesForwardKinematics(model, data, configuration)
        jacobian = pin.computeFrameJacobian(model, data, configuration, robot.tool_frame_id, pin.LOCAL)
        error = pin.log6(data.oMf[robot.tool_frame_id].inverse() * target).vector
        if np.linalg.norm(error) < 1e-11:
            return q
        step = jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + 1e-8 * np.eye(6), error)
        q = np.clip(q + step * min(1.0, 0.3 / np.max(np.abs(step))), lower, upper)
    return None


def _visible(camera: CameraModel, points: np.ndarray, margin: float = 10.0) -> np.ndarray:
    """(N,) True where every point (N, J, 3) is 5 cm or more in front of the camera and inside its image."""
    ahead = np.all(points[..., 2] > 0.05, axis=1)
    out = np.zeros(len(points), bool)
    out[ahead] = np.all(camera.inside(camera.project(points[ahead]), margin), axis=1)
    return out


def _reach(truth: Truth, rng: np.random.Generator) -> float:
    """The largest horizontal distance [m] of the tool from the root's z axis over random configurations."""
    q = truth.robot.random_joint_positions(500, rng, 0.0)
    root = replace(truth, base=pin.SE3.Identity(), tool_points=np.zeros((1, 3)))
    return float(np.max(np.linalg.norm(root.measure(q)[:, 0, :2], axis=1)))


def _workspace_centre(truth: Truth, rng: np.random.Generator) -> np.ndarray:
    """The mean tool position of random configurations, in the URDF root frame [m]."""
    q = truth.robot.random_joint_positions(200, rng, 0.1)
    root = replace(truth, base=pin.SE3.Identity(), tool_points=np.zeros((1, 3)))
    return root.measure(q)[:, 0].mean(axis=0)
