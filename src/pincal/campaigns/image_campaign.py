"""Simulated camera campaigns as images: each row's view of the board rendered, and the data file that names them.

The views are those of :func:`pincal.campaigns.cameras.board_campaign`
(with the board's outer squares in the image, as detection needs), each rendered by
:func:`pincal.campaigns.rendering.render_board` with the truth's camera
(intrinsics and distortion). ``occluded`` rows have something dark in
front of half the board: a checkerboard is then not found there, and those
rows are named and skipped on reading.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.io.boards import Board
from pincal.io.csv_write import measurements_bytes
from pincal.measurements.image import ImagePoints
from pincal.campaigns.cameras import board_outline
from pincal.campaigns.rendering import RenderSettings, render_board
from pincal.campaigns.simulate import Truth


@dataclass(frozen=True, eq=False)
class RenderedCampaign:
    """Images of a simulated campaign.

    Attributes:
        images: One (height, width) uint8 image per row.
        true_pixels: (N, J, 2) the board's corners projected by the true camera [px] (before any detection).
        occluded: The rows with half the board hidden.
    """

    images: tuple[np.ndarray, ...]
    true_pixels: np.ndarray
    occluded: tuple[int, ...]


def boards_in_camera(truth: Truth, model: ImagePoints) -> list[pin.SE3]:
    """The board frame in the camera frame at each row of ``model`` (wrist: inverted camera poses)."""
    positions, rotations = truth.measure_poses(model.joint_positions)
    poses = [pin.SE3(r, p) for p, r in zip(positions, rotations)]
    return [p.inverse() for p in poses] if model.mount == "wrist" else poses


def render_campaign(truth: Truth, model: ImagePoints, board: Board, rng: np.random.Generator,
                    settings: RenderSettings = RenderSettings(), occluded: int = 0) -> RenderedCampaign:
    """Render every row of ``model`` with the truth's camera (``model.camera``); ``occluded`` rows half hidden."""
    hidden = tuple(sorted(rng.choice(model.n_rows, size=min(occluded, model.n_rows), replace=False).tolist()))
    images, true_pixels = [], []
    for row, pose in enumerate(boards_in_camera(truth, model)):
        corners = board.layout() @ pose.rotation.T + pose.translation
        true_pixels.append(model.camera.project(corners))
        occluder = _half_of(model.camera.project(board_outline(board) @ pose.rotation.T + pose.translation), rng) \
            if row in hidden else None
        images.append(render_board(model.camera, board, pose, rng, settings, occluder))
    return RenderedCampaign(tuple(images), np.array(true_pixels), hidden)


def _half_of(corners: np.ndarray, rng: np.random.Generator) -> tuple[float, float, float, float]:
    """A rectangle over the left or right half of the board's box in the image (u0, v0, u1, v1) [px]."""
    (u0, v0), (u1, v1) = corners.min(axis=0) - 5.0, corners.max(axis=0) + 5.0
    middle = 0.5 * (u0 + u1)
    return (u0, v0, middle, v1) if rng.uniform() < 0.5 else (middle, v0, u1, v1)


def image_names(n_rows: int, prefix: str = "image") -> list[str]:
    """``image_0001.png`` ...: the file name of each row's image."""
    width = max(4, len(str(n_rows)))
    return [f"{prefix}_{k + 1:0{width}d}.png" for k in range(n_rows)]


def image_table_bytes(joint_names: Sequence[str], models: Sequence[ImagePoints], paths: Sequence[str]) -> bytes:
    """The data file of image rows: the joint readings, an ``image`` column (``paths``, relative to the file) and,
    with several models, a ``session`` column."""
    q = np.vstack([m.joint_positions for m in models])
    extra: dict[str, list] = {"image": list(paths)}
    if len({m.session for m in models}) > 1:
        extra["session"] = [m.session or "default" for m in models for _ in range(m.n_rows)]
    return measurements_bytes(joint_names, q, np.full((len(q), 0, 3), np.nan), extra_columns=extra)


def png_bytes(image: np.ndarray) -> bytes:
    """An image as PNG file bytes."""
    import cv2

    ok, data = cv2.imencode(".png", image)
    if not ok:
        raise RuntimeError("OpenCV could not encode the image as PNG")
    return data.tobytes()


def rendered_campaign(truth: Truth, instrument: str, n_rows: int, rng: np.random.Generator, sessions: int,
                      board: Board, settings: RenderSettings = RenderSettings(), occluded: int = 0,
                      collision=None) -> list[tuple[ImagePoints, RenderedCampaign]]:
    """A ``wrist-camera`` or ``tool-board`` campaign (:func:`~pincal.campaigns.cameras.board_campaign`), rendered.

    Each model (its pixels the true projections, without noise) with its
    images; ``occluded`` images per session have half the board hidden.
    """
    from pincal.campaigns.cameras import board_campaign

    pairs = board_campaign(truth, instrument, n_rows, 0.0, rng, sessions, board, collision)
    return [(model, render_campaign(placed, model, board, rng, settings, occluded)) for model, placed in pairs]
