"""Images of a calibration board as a real camera would take them: for testing detection on images, not points.

Each pixel is traced back through the camera's model (its distortion
inverted by Newton's method: the forward model is exactly
:meth:`~pincal.measurements.camera.CameraModel.project`) onto the board's
plane, where the print (:meth:`pincal.io.boards.Board.print_image`, with a
white margin of one square) is sampled. The pixel's area is integrated by
tracing ``supersampling`` x ``supersampling`` sub-pixels, each sampling the
print bilinearly at about one texel per sub-pixel, and averaging them. Then
what makes a real image: an uneven light (a gain and a gradient across the
image), the lens's blur (Gaussian, ``blur`` px), sensor noise (Gaussian,
``noise`` grey levels) and 8-bit quantisation. Pixel ``(0, 0)`` is the
centre of the top-left pixel, as in the camera model.

What is not rendered: the robot (no occlusion unless an ``occluder`` is
given), motion blur, the print's own flaws.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.io.boards import Board
from pincal.measurements.camera import CameraModel

#: Grey level of what lies behind the board (a table, the cell).
BACKGROUND = 90.0


@dataclass(frozen=True)
class RenderSettings:
    """How real the images look.

    Attributes:
        supersampling: Sub-pixels per pixel along each axis.
        blur: Standard deviation of the lens's Gaussian blur [px].
        noise: Standard deviation of the sensor noise [grey levels of 255].
        contrast: Range of the light's gain from image to image (the print's white is 255 times the gain).
    """

    supersampling: int = 2
    blur: float = 0.7
    noise: float = 2.0
    contrast: tuple[float, float] = (0.75, 0.95)


def render_board(camera: CameraModel, board: Board, board_in_camera: pin.SE3, rng: np.random.Generator,
                 settings: RenderSettings = RenderSettings(), occluder: tuple[float, float, float, float] | None = None,
                 ) -> np.ndarray:
    """(height, width) uint8 grey image of ``board`` seen by ``camera`` with the board frame at ``board_in_camera``.

    ``occluder``: a rectangle (u0, v0, u1, v1) [px] of something dark in front of the board (a cable, an arm).
    """
    if not (camera.width and camera.height):
        raise ValueError("rendering needs the camera's image size")
    import cv2

    factor = settings.supersampling
    x, y = _rays(camera, factor)  # normalised coordinates (x/z, y/z) of every sub-pixel, (h, w) each
    r = board_in_camera.rotation.astype(np.float32)
    t = board_in_camera.translation
    back = (r.T @ t).astype(np.float32)
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.float32(r[:, 2] @ t) / (x * r[0, 2] + y * r[1, 2] + r[2, 2])  # along the ray d = (x, y, 1)
        board_x = depth * (x * r[0, 0] + y * r[1, 0] + r[2, 0]) - back[0]  # R^T (depth d - t)
        board_y = depth * (x * r[0, 1] + y * r[1, 1] + r[2, 1]) - back[1]
    seen = np.isfinite(depth) & (depth > 0) & (r[:, 2] @ t < 0)  # in front, and the printed side faces the camera
    texture, map_x, map_y = _print_coordinates(board, board_x, board_y, camera, board_in_camera, factor)
    map_x[~seen] = -10.0
    map_y[~seen] = -10.0
    image = cv2.remap(texture, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                      borderValue=BACKGROUND)
    image = cv2.resize(image, (camera.width, camera.height), interpolation=cv2.INTER_AREA) if factor > 1 else image
    return _as_taken(image, camera, rng, settings, occluder)


def _print_coordinates(board: Board, board_x: np.ndarray, board_y: np.ndarray, camera: CameraModel,
                       board_in_camera: pin.SE3, factor: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The print with its white margin, at about one texel per sub-pixel, and each sub-pixel's place on it."""
    corners = board.layout() @ board_in_camera.rotation.T + board_in_camera.translation
    nearest = max(float(corners[:, 2].min()), 0.05)
    texels = int(np.clip(np.ceil(camera.fx * factor * board.square / nearest), 8, 400))
    face = board.print_image(texels).astype(np.float32)
    texture = np.pad(face, texels, constant_values=255.0)  # one white square all round
    across, down = board.squares
    left, top = -(across / 2 + 1) * board.square, (down / 2 + 1) * board.square
    step = board.square / texels
    map_x = ((board_x - np.float32(left)) / np.float32(step) - np.float32(0.5)).astype(np.float32)
    map_y = ((np.float32(top) - board_y) / np.float32(step) - np.float32(0.5)).astype(np.float32)
    return texture, map_x, map_y


def _as_taken(image: np.ndarray, camera: CameraModel, rng: np.random.Generator, settings: RenderSettings,
              occluder) -> np.ndarray:
    """The light, an occluder, the lens's blur, the sensor's noise and 8 bits."""
    import cv2

    v, u = np.mgrid[0 : camera.height, 0 : camera.width].astype(np.float32)
    slope = rng.uniform(-0.15, 0.15, 2) / max(camera.width, camera.height)
    light = rng.uniform(*settings.contrast) * (1.0 + slope[0] * (u - camera.cx) + slope[1] * (v - camera.cy))
    image = image * light
    if occluder is not None:
        u0, v0, u1, v1 = (int(round(c)) for c in occluder)
        image[max(v0, 0) : max(v1, 0), max(u0, 0) : max(u1, 0)] = 30.0
    if settings.blur > 0:
        image = cv2.GaussianBlur(image, (0, 0), settings.blur)
    image = image + rng.normal(0.0, settings.noise, image.shape)
    return np.clip(np.round(image), 0, 255).astype(np.uint8)


@lru_cache(maxsize=4)
def _rays(camera: CameraModel, factor: int) -> tuple[np.ndarray, np.ndarray]:
    """(height f, width f) x/z and y/z (float32) of the ray through every sub-pixel's centre.

    Exact (Newton) on a grid of every fourth sub-pixel and its edges, bicubic
    splines between: the map is smooth, and the splines are within 1e-4 px of it.
    """
    from scipy.interpolate import RectBivariateSpline

    step = 1.0 / factor
    u = (np.arange(camera.width * factor) + 0.5) * step - 0.5
    v = (np.arange(camera.height * factor) + 0.5) * step - 0.5
    coarse_u, coarse_v = np.unique(np.append(u[::4], u[-1])), np.unique(np.append(v[::4], v[-1]))
    grid = undistort(camera, np.stack(np.meshgrid(coarse_u, coarse_v), axis=-1))
    out = []
    for axis in (0, 1):
        spline = RectBivariateSpline(coarse_v, coarse_u, grid[..., axis], kx=3, ky=3)
        values = spline(v, u).astype(np.float32)
        values.flags.writeable = False
        out.append(values)
    return out[0], out[1]


def undistort(camera: CameraModel, pixels: np.ndarray, iterations: int = 30) -> np.ndarray:
    """(..., 2) normalised coordinates (x/z, y/z) that ``camera`` projects to ``pixels`` (..., 2).

    Newton's method on the projection of points at unit depth, from the
    undistorted pinhole guess; exact to round-off where the distortion is
    invertible (within the image of any real lens).
    """
    target = np.asarray(pixels, float)
    guess = np.stack([(target[..., 0] - camera.cx) / camera.fx, (target[..., 1] - camera.cy) / camera.fy], axis=-1)
    for _ in range(iterations):
        points = np.concatenate([guess, np.ones(guess.shape[:-1] + (1,))], axis=-1)
        projected, jacobian = camera.project_with_jacobian(points)
        error = target - projected
        if np.max(np.abs(error)) < 1e-9:
            break
        step = np.linalg.solve(jacobian[..., :2], error[..., None])[..., 0]  # at z = 1, d(pixel)/d(x, y)
        guess = guess + step
    return guess
