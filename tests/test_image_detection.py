"""Boards in images: their names, their prints rendered as a camera sees them, and OpenCV's corners in their order.

Rendered views of a 640 x 512 camera with strong barrel distortion, turned
every way about its axis (so that OpenCV's order starts at every corner of
the grid): the checkerboard's and the ChArUco board's corners are found
within 0.1 px RMS of their true projections, in the board's numbering; half
a ChArUco board keeps its corners by id; a hidden board says why. Image
files: grey, colour and 16-bit ones read, broken ones refused naming them.
"""

from __future__ import annotations

import cv2
import numpy as np
import pinocchio as pin
import pytest

from pincal.campaigns.cameras import looking_at
from pincal.campaigns.rendering import RenderSettings, render_board, undistort
from pincal.errors import DataError
from pincal.io.board_detection import MIN_CORNERS, detect_board
from pincal.io.boards import parse_board
from pincal.io.images import decode_grey, image_files, read_grey
from pincal.measurements.camera import CameraModel
from pincal.measurements.image import checkerboard

SMALL = CameraModel(450.0, 452.0, 320.5, 256.0, (-0.25, 0.1, 1e-4, 2e-4, -0.02), 640, 512, "small")


def _views(count: int, rng: np.random.Generator) -> list[pin.SE3]:
    """The board in the camera frame, seen from 0.25-0.4 m, up to 30 degrees off its normal, any roll."""
    out = []
    for roll in np.linspace(-np.pi, np.pi, count, endpoint=False) + rng.uniform(-0.2, 0.2, count):
        direction = pin.exp3(rng.normal(size=3) * np.array([1.0, 1.0, 0.0]) * np.radians(15)) @ [0.0, 0.0, 1.0]
        camera = looking_at(direction * rng.uniform(0.3, 0.4), np.append(rng.uniform(-0.01, 0.01, 2), 0.0), roll)
        out.append(camera.inverse())
    return out


def _true_pixels(board, pose: pin.SE3) -> np.ndarray:
    return SMALL.project(board.layout() @ pose.rotation.T + pose.translation)


@pytest.mark.parametrize("spec", ["7x4x0.025", "charuco:7x5x0.03x0.022:4X4_50"])
def test_corners_found_in_the_board_s_order_within_a_tenth_of_a_pixel(spec):
    board, rng = parse_board(spec), np.random.default_rng(1)
    errors = []
    for pose in _views(6, rng):
        found = detect_board(board, render_board(SMALL, board, pose, rng))
        assert found.usable and found.n_found == board.n_points, found.reason
        errors.append(found.pixels - _true_pixels(board, pose))
    errors = np.concatenate(errors)
    assert np.sqrt(np.mean(np.sum(errors**2, axis=1))) < 0.1 and np.abs(errors).max() < 0.5


def test_half_a_charuco_board_keeps_its_corners_and_a_hidden_board_says_why():
    board, rng = parse_board("charuco:7x5x0.03x0.022:4X4_50"), np.random.default_rng(2)
    pose = _views(1, rng)[0]
    true = _true_pixels(board, pose)
    left = true[:, 0] < np.median(true[:, 0])
    u0, v0 = true.min(axis=0) - 40
    half = (u0, v0, np.median(true[:, 0]) + 5, true[:, 1].max() + 40)
    found = detect_board(board, render_board(SMALL, board, pose, rng, occluder=half))
    seen = np.isfinite(found.pixels[:, 0])
    assert found.usable and MIN_CORNERS <= found.n_found < board.n_points and "partly" in found.reason
    assert not (seen & left).any()  # none of the hidden corners is claimed
    assert np.abs(found.pixels[seen] - true[seen]).max() < 0.3  # the others carry their own ids
    checker = parse_board("7x4x0.025")
    hidden = detect_board(checker, render_board(SMALL, checker, pose, rng, occluder=(0, 0, 640, 512)))
    assert not hidden.usable and np.isnan(hidden.pixels).all() and "not found" in hidden.reason
    wrong = detect_board(parse_board("charuco:7x5x0.03x0.022:5X5_50"), render_board(SMALL, board, pose, rng))
    assert not wrong.usable and "another dictionary" in wrong.reason


def test_rendering_traces_the_camera_s_own_model():
    """The sub-pixel rays invert the projection (Newton), and the print's squares are where the board says."""
    rng = np.random.default_rng(3)
    pixels = np.column_stack([rng.uniform(-0.5, 639.5, 500), rng.uniform(-0.5, 511.5, 500)])
    rays = undistort(SMALL, pixels)
    np.testing.assert_allclose(SMALL.project(np.column_stack([rays, np.ones(500)])), pixels, atol=1e-8)
    board = parse_board("7x4x0.025")
    face = board.print_image(10)
    assert face.shape == (50, 80) and face[-5, 5] == 0 and face[-5, 15] == 255  # the bottom-left square is black
    clean = render_board(SMALL, board, _views(1, rng)[0], rng, RenderSettings(noise=0.0, blur=0.0))
    assert clean.dtype == np.uint8 and clean.shape == (512, 640) and clean.min() < 40 and clean.max() > 150
    np.testing.assert_array_equal(board.layout(), checkerboard(7, 4, 0.025))


def test_board_names():
    board = parse_board("charuco:8x6x0.04x0.03:dict_4x4_50")
    assert (board.kind, board.grid, board.n_points, board.dictionary) == ("charuco", (7, 5), 35, "DICT_4X4_50")
    assert parse_board(board.text) == board and parse_board("9x6x0.03").text == "9x6x0.03"
    assert parse_board("8x6x0.03").symmetric and not parse_board("9x6x0.03").symmetric
    assert parse_board("charuco:8x6x0.04x0.03:APRILTAG_36h11").dictionary == "DICT_APRILTAG_36h11"
    for text, fragment in (("9x6", "COLUMNSxROWSxSQUARE"), ("1x6x0.03", "COLUMNSxROWSxSQUARE"),
                           ("9x6x0.03x0.02", "COLUMNSxROWSxSQUARE"), ("9x6xnan", "COLUMNSxROWSxSQUARE"),
                           ("charuco:8x6x0.04:4X4_50", "charuco:COLUMNS"), ("charuco:8x6x0.04x0.05:4X4_50", "smaller"),
                           ("charuco:8x6x0.04x0.03:6X6_7", "dictionary"),
                           ("charuco:40x40x0.01x0.008:4X4_50", "holds 50")):
        with pytest.raises(DataError, match=fragment):
            parse_board(text)


def test_image_files(tmp_path):
    grey = (np.arange(64 * 48) % 251).astype(np.uint8).reshape(48, 64)
    cv2.imwrite(str(tmp_path / "a.png"), grey)
    cv2.imwrite(str(tmp_path / "b.png"), np.dstack([grey, grey, grey]))
    cv2.imwrite(str(tmp_path / "c.png"), grey.astype(np.uint16) * 200)
    (tmp_path / "notes.txt").write_text("not an image")
    np.testing.assert_array_equal(read_grey(tmp_path / "a.png"), grey)
    np.testing.assert_array_equal(read_grey(tmp_path / "b.png"), grey)
    deep = read_grey(tmp_path / "c.png")  # 16 bits scaled to 8 over their range
    assert deep.dtype == np.uint8 and deep.max() == 255 and deep.min() == 0
    assert [p.name for p in image_files(tmp_path)] == ["a.png", "b.png", "c.png"]
    (tmp_path / "d.png").write_bytes(b"\x89PNG\r\n\x1a\n broken")
    for path, fragment in ((tmp_path / "d.png", "not an image OpenCV can read"),
                           (tmp_path / "none.png", "cannot read")):
        with pytest.raises(DataError, match=fragment):
            read_grey(path)
    with pytest.raises(DataError, match="not an image"):
        decode_grey(b"", "empty")
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataError, match="no image files"):
        image_files(tmp_path / "empty")
