"""Data files that name images: each row's image read, the board detected in it, the pixels put in the table.

An ``image`` column holds each row's image file, relative to the CSV's
folder (or absolute). Every image is read (:mod:`pincal.io.images`) and the
board found in it (:mod:`pincal.io.board_detection`). Rows whose image shows
no usable view of the board are kept without pixels (they give no
residual) and named with the reason; rows where only part of a ChArUco
board is seen keep the corners found. An image that cannot be read, images
of different sizes, or a board found in none of the images is bad input.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from pincal.records import dataclass
from pincal.errors import DataError
from pincal.io.board_detection import detect_board
from pincal.io.boards import Board
from pincal.io.images import read_grey


@dataclass(frozen=True)
class ImageRow:
    """One row's image that gave no view, or only part of one.

    Attributes:
        line: The row's line in the data file.
        image: The image file, as the data file names it.
        reason: Why (the detector's words).
        skipped: True if the row gives no residual (no usable view).
    """

    line: int
    image: str
    reason: str
    skipped: bool


@dataclass(frozen=True)
class ImageDetections:
    """What detecting the board in a data file's images found.

    Attributes:
        source: The data file.
        board: The board looked for.
        size: (width, height) of the images [px].
        images: How many images the file names.
        rows: The images that gave no view or a partial one.
        files: Every image file read (inputs, which no output may overwrite).
    """

    source: str
    board: Board
    size: tuple[int, int]
    images: int
    rows: tuple[ImageRow, ...]
    files: tuple[Path, ...] = ()

    @property
    def skipped(self) -> tuple[ImageRow, ...]:
        return tuple(r for r in self.rows if r.skipped)

    @property
    def used(self) -> int:
        return self.images - len(self.skipped)

    def messages(self) -> tuple[list[str], list[str]]:
        """(warnings, notes): the images skipped, and those seen only in part."""
        warnings = [f"{self.source}, line {r.line}: image {r.image} skipped: {r.reason}" for r in self.skipped]
        notes = [f"{self.source}, line {r.line}: image {r.image}: {r.reason}" for r in self.rows if not r.skipped]
        return warnings, notes

    def as_dict(self) -> dict:
        return {
            "file": self.source, "board": self.board.text, "width": self.size[0], "height": self.size[1],
            "images": self.images, "used": self.used,
            "skipped": [{"line": r.line, "image": r.image, "reason": r.reason} for r in self.skipped],
            "partial": [{"line": r.line, "image": r.image, "reason": r.reason} for r in self.rows if not r.skipped],
        }


def detect_in_table(table, board: Board | None, size: tuple[int, int] | None = None, told: str = ""):
    """The table with the pixels of ``board`` detected in each row's image, and what was found.

    ``size``: the (width, height) the images must have (what ``told`` says: a camera file, ``size=``), if known.

    Raises:
        DataError: No board given; an image missing, unreadable or of another size; the board in none of them.
    """
    if board is None:
        raise DataError(f"{table.source}: an 'image' column needs the board to find in the images: "
                        "--data FILE:board=9x6x0.03 (or board=charuco:COLUMNSxROWSxSQUARExMARKER:DICT)")
    if board.symmetric:
        raise DataError(f"{table.source}: board {board.text} looks the same turned by half a turn (both corner counts "
                        "odd or both even), so the corners' order cannot be told in images; use a checkerboard with "
                        "one count odd and the other even, or a ChArUco board")
    folder = Path(table.source).parent
    pixels = np.full((table.n_rows, board.n_points, 2), np.nan)
    rows, files = [], []
    for r, name in enumerate(table.images):
        at = f"{table.source}, line {int(table.lines[r])}, column 'image'"
        if not name:
            raise DataError(f"{at}: empty cell (name the row's image)")
        path = Path(name) if Path(name).is_absolute() else folder / name
        if path.is_dir():
            raise DataError(f"{at}: {path} is a folder; name one image file per row")
        if not path.is_file():
            raise DataError(f"{at}: no image file {path}")
        files.append(path)
        try:
            image = read_grey(path)
        except DataError as exc:
            raise DataError(f"{at}: {exc}") from None
        if size is None:
            size, told = (image.shape[1], image.shape[0]), "the images before it"
        elif (image.shape[1], image.shape[0]) != size:
            raise DataError(f"{at}: {name} is {image.shape[1]}x{image.shape[0]} pixels, but {told} "
                            f"{size[0]}x{size[1]}: one camera takes images of one size")
        found = detect_board(board, image)
        if found.usable:
            pixels[r] = found.pixels
        if found.reason:
            rows.append(ImageRow(int(table.lines[r]), name, found.reason, not found.usable))
    detections = ImageDetections(table.source, board, size, table.n_rows, tuple(rows), tuple(files))
    if detections.used == 0:
        first = detections.skipped[0]
        raise DataError(f"{table.source}: board {board.text} is found in none of its {table.n_rows} images (line "
                        f"{first.line}, {first.image}: {first.reason}); is it the board in the images?")
    pixels.flags.writeable = False
    return replace(table, pixels=pixels), detections
