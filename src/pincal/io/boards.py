"""Camera calibration boards: how a board is named, where its corners are, and what its print looks like.

Two kinds, named as on the command line:

* ``COLUMNSxROWSxSQUARE``: a checkerboard of ``COLUMNS`` by ``ROWS`` inner
  corners and squares of side ``SQUARE`` [m] (``9x6x0.03``: 10 by 7 squares).
  For OpenCV to tell the board from itself turned half a turn, one count is
  odd and the other even (detection refuses the others).
* ``charuco:COLUMNSxROWSxSQUARExMARKER:DICT``: a ChArUco board of
  ``COLUMNS`` by ``ROWS`` squares (``(COLUMNS-1) x (ROWS-1)`` inner corners,
  each known by its id, so that part of the board is enough), square and
  marker sides [m], ArUco dictionary ``DICT`` (``4X4_50``, ``5X5_100``,
  ``APRILTAG_36h11``, ...; ``DICT_`` in front is optional).

The board frame (both kinds): the origin at the middle of the corner grid,
``x`` to the right on the print, ``y`` up on it, ``z`` out of the printed
face toward the camera that sees it. Corners are numbered row by row
(``COLUMNS`` inner corners per row for a checkerboard; ``COLUMNS - 1`` for
ChArUco, its ids) from the corner at ``(-x, -y)``: the bottom-left one on
the print. The bottom-left square of a checkerboard is black; a ChArUco
board's squares and markers are OpenCV's (``cv2.aruco.CharucoBoard``) with
its top-left square at the print's top left.
"""

from __future__ import annotations

import math
import re

import numpy as np

from pincal.records import dataclass
from pincal.errors import DataError

_SIZES = re.compile(r"(\d+)x(\d+)x([0-9.eE+-]+)(?:x([0-9.eE+-]+))?")


#: Most corners (or squares) of a board: printed boards have tens to hundreds.
MAX_CORNERS = 10_000

@dataclass(frozen=True)
class Board:
    """A calibration board (see the module docstring).

    Attributes:
        kind: ``"checkerboard"`` or ``"charuco"``.
        columns, rows: Inner corners (checkerboard) or squares (ChArUco) along ``x`` and ``y``.
        square: Side of a square [m].
        marker: Side of a ChArUco marker [m] (0 for a checkerboard).
        dictionary: The ArUco dictionary's OpenCV name (``DICT_4X4_50``), '' for a checkerboard.
    """

    kind: str
    columns: int
    rows: int
    square: float
    marker: float = 0.0
    dictionary: str = ""

    @property
    def text(self) -> str:
        """The board as it is named on the command line."""
        if self.kind == "checkerboard":
            return f"{self.columns}x{self.rows}x{self.square:g}"
        return f"charuco:{self.columns}x{self.rows}x{self.square:g}x{self.marker:g}:{self.dictionary[5:]}"

    @property
    def grid(self) -> tuple[int, int]:
        """Inner corners along ``x`` and ``y``."""
        if self.kind == "checkerboard":
            return self.columns, self.rows
        return self.columns - 1, self.rows - 1

    @property
    def n_points(self) -> int:
        columns, rows = self.grid
        return columns * rows

    @property
    def symmetric(self) -> bool:
        """True for a checkerboard that looks the same turned by half a turn (both counts odd or both even)."""
        return self.kind == "checkerboard" and (self.columns + self.rows) % 2 == 0

    def layout(self) -> np.ndarray:
        """(J, 3) the corners in the board frame [m], in their numbering (z = 0)."""
        return grid_corners(*self.grid, self.square)

    @property
    def squares(self) -> tuple[int, int]:
        """Squares along ``x`` and ``y``."""
        return (self.columns + 1, self.rows + 1) if self.kind == "checkerboard" else (self.columns, self.rows)

    def opencv_board(self):
        """The ``cv2.aruco.CharucoBoard`` of a ChArUco board."""
        import cv2

        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard(self.squares, self.square, self.marker, dictionary)

    def print_image(self, pixels_per_square: int) -> np.ndarray:
        """(rows, columns) uint8 the printed face, squares only (no margin), top row first: 0 black, 255 white.

        Pixel ``(i, j)`` covers board ``x`` from ``-W/2 + j p`` to ``-W/2 + (j + 1) p`` and
        ``y`` from ``H/2 - i p`` down to ``H/2 - (i + 1) p`` (``p`` = square / pixels_per_square,
        ``W x H`` the squares' extent).
        """
        across, down = self.squares
        size = (across * pixels_per_square, down * pixels_per_square)
        if self.kind == "charuco":
            return self.opencv_board().generateImage(size, marginSize=0, borderBits=1)
        rows, columns = np.indices((down, across))
        black = (columns + (down - 1 - rows)) % 2 == 0  # the bottom-left square (column 0, bottom row) is black
        squares = np.where(black, 0, 255).astype(np.uint8)
        return np.kron(squares, np.ones((pixels_per_square, pixels_per_square), np.uint8))


def grid_corners(columns: int, rows: int, square: float) -> np.ndarray:
    """(columns x rows, 3) corners of a grid in its frame [m]: z = 0, centred, row by row from (-x, -y)."""
    i, j = np.meshgrid(np.arange(columns), np.arange(rows))
    corners = np.column_stack([i.ravel(), j.ravel(), np.zeros(i.size)]) * square
    return corners - np.array([(columns - 1) * square / 2, (rows - 1) * square / 2, 0.0])


def parse_board(text: str) -> Board:
    """The board named ``text`` (one ``error:``-ready :class:`DataError` if malformed)."""
    kind, _, rest = text.partition(":") if text.startswith("charuco:") else ("checkerboard", "", text)
    sizes, _, dictionary = rest.partition(":")
    match = _SIZES.fullmatch(sizes.strip())
    if kind == "checkerboard":
        if match and match[4] is None:
            board = _checked(Board(kind, int(match[1]), int(match[2]), _length(match[3])), text)
            if board is not None:
                return board
        raise DataError(f"board '{text}': give COLUMNSxROWSxSQUARE (a checkerboard's inner corners, the square's "
                        "side in metres, e.g. 9x6x0.03) or charuco:COLUMNSxROWSxSQUARExMARKER:DICT")
    name = _dictionary(dictionary)
    if match and match[4] is not None and name:
        board = _checked(Board("charuco", int(match[1]), int(match[2]), _length(match[3]), _length(match[4]), name),
                         text)
        if board is not None:
            return board
    raise DataError(f"board '{text}': give charuco:COLUMNSxROWSxSQUARExMARKER:DICT (squares along x and y, 3 or "
                    "more; square and marker sides in metres, the marker the smaller; an ArUco dictionary such as "
                    "4X4_50 or APRILTAG_36h11), e.g. charuco:8x6x0.04x0.03:4X4_50")


def _checked(board: Board, text: str) -> Board | None:
    least = 2 if board.kind == "checkerboard" else 3
    if board.columns < least or board.rows < least or not 0 < board.square < 10:
        return None
    if board.columns * board.rows > MAX_CORNERS:  # before any layout: 10^6 x 10^6 corners would be terabytes
        raise DataError(f"board '{text}': {board.columns} x {board.rows} corners; a calibration board has at most "
                        f"{MAX_CORNERS:,}")
    if board.kind == "charuco":
        if not 0 < board.marker < board.square:
            return None
        import cv2

        needed = (board.columns * board.rows) // 2
        available = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, board.dictionary)).bytesList.shape[0]
        if needed > available:
            raise DataError(f"board '{text}': {needed} markers, but {board.dictionary} holds {available}")
    return board


def _length(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        return math.nan
    return value if math.isfinite(value) else math.nan


def _dictionary(text: str) -> str:
    """The OpenCV name of an ArUco dictionary (``4X4_50`` -> ``DICT_4X4_50``), or '' if there is none."""
    import cv2

    text = text.strip()
    wanted = text.upper() if text.upper().startswith("DICT_") else "DICT_" + text.upper()
    names = {n.upper(): n for n in dir(cv2.aruco) if n.startswith("DICT_") and isinstance(getattr(cv2.aruco, n), int)}
    return names.get(wanted, "")
