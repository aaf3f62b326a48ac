"""A camera target's known layout: a CSV of its points, or a checkerboard's size.

Target file: a CSV with a header ``x, y, z`` and one row per target point
[m] in the target's frame, in the order of the image columns (row 1 is
``u1, v1``). A checkerboard is given as ``COLUMNSxROWSxSQUARE``: its inner
corners (``9x6x0.03``: 9 by 6 corners, 30 mm squares), row by row from the
corner at ``(-(COLUMNS-1) SQUARE/2, -(ROWS-1) SQUARE/2, 0)``.
"""

from __future__ import annotations

import csv
import math
import os

import numpy as np

from pincal.errors import DataError


def read_target(path: str | os.PathLike) -> np.ndarray:
    """(J, 3) the target points of a target file [m]."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            rows = [r for r in csv.reader(f) if any(c.strip() for c in r)]
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: cannot read the target file ({getattr(exc, 'strerror', None) or exc})") from None
    if not rows or [c.strip() for c in rows[0]] != ["x", "y", "z"]:
        raise DataError(f"{path}, line 1: a target file's header is x,y,z")
    points = []
    for line, row in enumerate(rows[1:], start=2):
        if len(row) != 3:
            raise DataError(f"{path}, line {line}: {len(row)} cells, expected 3 (x, y, z)")
        values = []
        for name, cell in zip("xyz", row):
            try:
                value = float(cell)
            except ValueError:
                value = math.nan
            if not math.isfinite(value) or abs(value) > 100.0:
                raise DataError(f"{path}, line {line}, column '{name}': {cell.strip()!r} is not a target coordinate "
                                "(a finite number of metres)")
            values.append(value)
        points.append(values)
    if len(points) < 4:
        raise DataError(f"{path}: {len(points)} target points; a target needs 4 or more")
    return np.array(points)


def board_layout(text: str) -> np.ndarray:
    """The corners of the board ``text`` (see :func:`pincal.io.boards.parse_board`), in its frame [m]."""
    from pincal.io.boards import parse_board

    return parse_board(text).layout()
