"""Find a calibration board's corners in an image, with OpenCV, in the board's own numbering.

* Checkerboards: ``cv2.findChessboardCornersSB`` (all inner corners or
  none), then ``cv2.cornerSubPix`` in a window of half-size a third of the
  corners' spacing. OpenCV's order may start at any corner of the grid; the corners
  are put in the board's numbering (:mod:`pincal.io.boards`) by the
  handedness of the grid in the image (the camera sees the printed face)
  and by the black square outside corner 1.
* ChArUco boards: ``cv2.aruco.CharucoDetector`` (markers found, corners
  between them interpolated), then ``cv2.cornerSubPix`` in a window inside
  the white margin around the markers; every corner carries its id, so a
  part of the board is enough.

An image in which the board is not found, or found only in part, says why
(:attr:`Detection.reason`).
"""

from __future__ import annotations

import numpy as np

from pincal.records import dataclass
from pincal.io.boards import Board

#: Fewest corners of a ChArUco board that make a view (a pose needs 4 points not on a line; a few more for safety).
MIN_CORNERS = 6


@dataclass(frozen=True)
class Detection:
    """The corners found in one image.

    Attributes:
        pixels: (J, 2) ``u, v`` of each board corner [px], NaN where not found.
        reason: '' when the whole board was found; else why not, or why only in part.
    """

    pixels: np.ndarray
    reason: str = ""

    @property
    def n_found(self) -> int:
        return int(np.all(np.isfinite(self.pixels), axis=1).sum())

    @property
    def usable(self) -> bool:
        """Enough corners for a view (all of a checkerboard; :data:`MIN_CORNERS` of a ChArUco board)."""
        return self.n_found >= MIN_CORNERS


def detect_board(board: Board, image: np.ndarray) -> Detection:
    """The corners of ``board`` in the grey ``image`` (uint8, (height, width))."""
    if board.kind == "charuco":
        return _charuco(board, image)
    return _checkerboard(board, image)


def _checkerboard(board: Board, image: np.ndarray) -> Detection:
    import cv2

    none = np.full((board.n_points, 2), np.nan)
    columns, rows = board.grid
    found, corners = cv2.findChessboardCornersSB(image, (columns, rows), flags=cv2.CALIB_CB_NORMALIZE_IMAGE)
    if not found or corners is None or corners.size != 2 * board.n_points:
        return Detection(none, f"the {columns}x{rows} checkerboard is not found (hidden, partly outside the image, "
                               "too small or blurred, or another board)")
    grid = _in_board_order(image, corners.reshape(rows, columns, 2).astype(np.float64))
    if grid is None:
        return Detection(none, "the checkerboard's orientation cannot be told (the squares outside its corners are "
                               "not in the image)")
    return Detection(_refined(image, grid.reshape(-1, 2), _spacing(grid) / 3.0))


def _spacing(grid: np.ndarray) -> float:
    """The shortest distance between neighbouring corners of a (rows, columns, 2) grid [px] (NaN: not found)."""
    return float(min(np.nanmin(np.linalg.norm(np.diff(grid, axis=a), axis=-1)) for a in (0, 1)))


def _refined(image: np.ndarray, pixels: np.ndarray, window: float) -> np.ndarray:
    """The corners refined by ``cv2.cornerSubPix`` in a window of half-size ``window`` [px] (2 to 10)."""
    import cv2

    half = int(np.clip(window, 2, 10))
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-4)
    refined = cv2.cornerSubPix(image, pixels.reshape(-1, 1, 2).astype(np.float32), (half, half), (-1, -1), criteria)
    return refined.reshape(-1, 2).astype(np.float64)


def _in_board_order(image: np.ndarray, grid: np.ndarray) -> np.ndarray | None:
    """(rows, columns, 2) the corners row by row from corner 1, or None if the orientation cannot be told.

    Of the four ways to read OpenCV's rows of corners, two have the board's
    handedness as seen from its printed side (``x`` to ``y`` turns
    clockwise in the image, whose ``v`` points down); of those, the one
    whose corner 1 has the black square outside it (where that square is
    outside the image, the other's has a white one).
    """
    candidates = []
    for flipped in (grid, grid[::-1], grid[:, ::-1], grid[::-1, ::-1]):
        x, y = flipped[0, 1] - flipped[0, 0], flipped[1, 0] - flipped[0, 0]
        if x[0] * y[1] - x[1] * y[0] < 0:
            candidates.append(flipped)
    if len(candidates) != 2:
        return None
    first, second = candidates  # one is the other turned by half a turn
    a, b = _outer_contrast(image, first), _outer_contrast(image, second)
    if a is None and b is None:
        return None
    # The board's order has a black square outside corner 1, the other a white one outside its own.
    black_first = a < b if a is not None and b is not None else (a < 0 if a is not None else b > 0)
    return first if black_first else second


def _outer_contrast(image: np.ndarray, grid: np.ndarray) -> float | None:
    """Grey of the square outside corner 1 minus that of its white neighbour (negative: the board's order)."""
    corner, x, y = grid[0, 0], grid[0, 1] - grid[0, 0], grid[1, 0] - grid[0, 0]
    outer = _mean_grey(image, corner - 0.5 * x - 0.5 * y, 0.15 * min(np.linalg.norm(x), np.linalg.norm(y)))
    beside = _mean_grey(image, corner + 0.5 * x - 0.5 * y, 0.15 * min(np.linalg.norm(x), np.linalg.norm(y)))
    return None if outer is None or beside is None else outer - beside


def _mean_grey(image: np.ndarray, centre: np.ndarray, radius: float) -> float | None:
    r = max(int(radius), 1)
    u, v = int(round(centre[0])), int(round(centre[1]))
    if u - r < 0 or v - r < 0 or u + r >= image.shape[1] or v + r >= image.shape[0]:
        return None
    return float(image[v - r : v + r + 1, u - r : u + r + 1].mean())


def _charuco(board: Board, image: np.ndarray) -> Detection:
    import cv2

    detector = cv2.aruco.CharucoDetector(board.opencv_board())
    corners, ids, markers, _ = detector.detectBoard(image)
    pixels = np.full((board.n_points, 2), np.nan)
    columns, rows = board.grid
    if ids is not None and len(ids):
        opencv_ids = ids.reshape(-1).astype(int)
        column, row_from_top = opencv_ids % columns, opencv_ids // columns
        # OpenCV's rows run down the print, the board's up it.
        pixels[(rows - 1 - row_from_top) * columns + column] = corners.reshape(-1, 2)
    found = int(np.isfinite(pixels[:, 0]).sum())
    if found:  # the window stays in the white margin around the markers, which would pull the corner
        seen = np.isfinite(pixels[:, 0])
        margin = (board.square - board.marker) / (2.0 * board.square)
        pixels[seen] = _refined(image, pixels[seen], 0.8 * margin * _spacing(pixels.reshape(rows, columns, 2)))
    if found == board.n_points:
        return Detection(pixels)
    if found == 0:
        seen = 0 if markers is None else len(markers)
        return Detection(pixels, f"the ChArUco board is not found ({seen} of its markers seen: hidden, outside the "
                                 "image, too small or blurred, or another dictionary)")
    if found < MIN_CORNERS or _on_a_line(pixels):
        return Detection(np.full_like(pixels, np.nan), f"the ChArUco board is only partly seen: {found} of "
                                                       f"{board.n_points} corners, too few or on a line for a view")
    return Detection(pixels, f"the ChArUco board is only partly seen: {found} of {board.n_points} corners")


def _on_a_line(pixels: np.ndarray) -> bool:
    seen = pixels[np.isfinite(pixels[:, 0])]
    spread = np.linalg.svd(seen - seen.mean(axis=0), compute_uv=False)
    return bool(spread[-1] < 1e-3 * spread[0])
