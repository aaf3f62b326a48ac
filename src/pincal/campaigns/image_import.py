"""``pincal import-images``: a folder of images and a table of joint readings -> the pixel table ``calibrate`` reads.

Each row of the joints table goes with one image: the one its ``image``
column names (relative to the folder), or, without that column, the
folder's images in the order of their names (as many as rows). The board is
detected in every image (:mod:`pincal.io.board_detection`); the written
table holds the joints table's columns as they were, the image's name in a
``source_image`` column (``calibrate`` names and ignores it) and the
corners' pixels ``u1, v1, ..., uJ, vJ`` (empty where a ChArUco corner is
not seen). Rows whose image gives no view are left out, each named with the
reason.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

import numpy as np

from pincal.records import dataclass
from pincal.errors import DataError
from pincal.io.board_detection import detect_board
from pincal.io.boards import Board
from pincal.io.images import image_files, read_grey

#: The column of the written table naming each row's image (not read by ``calibrate``).
SOURCE_COLUMN = "source_image"


@dataclass(frozen=True)
class ImageImport:
    """What :func:`import_images` read and made.

    Attributes:
        table: The pixel table (CSV bytes).
        board: The board detected.
        size: (width, height) of the images [px].
        rows: Rows written.
        skipped: (image, reason) of the images that gave no view.
        partial: (image, reason) of the images where part of a ChArUco board was seen.
        files: The image files read (inputs, which no output may overwrite).
    """

    table: bytes
    board: Board
    size: tuple[int, int]
    rows: int
    skipped: tuple[tuple[str, str], ...]
    partial: tuple[tuple[str, str], ...]
    files: tuple[Path, ...] = ()

    def summary(self, out: str) -> list[str]:
        """Lines for the terminal: what was written, what skipped and why, and how to calibrate with it."""
        lines = [f"wrote {self.rows} rows to {out}: board {self.board.text} found in {self.rows} of "
                 f"{self.rows + len(self.skipped)} images of {self.size[0]}x{self.size[1]} pixels"]
        lines += [f"warning: {image} skipped: {reason}" for image, reason in self.skipped]
        lines += [f"note: {image}: {reason}" for image, reason in self.partial]
        lines.append(f"calibrate with --data {out}:board={self.board.text},size={self.size[0]}x{self.size[1]},"
                     "mount=wrist (or mount=fixed for a camera watching a board on the tool)")
        return lines


def import_images(folder: str | os.PathLike, joints: str | os.PathLike, board: Board) -> ImageImport:
    """Detect ``board`` in the images of ``folder``, paired with the rows of ``joints``.

    Raises:
        DataError: The joints table is malformed or does not pair with the images, an image cannot be
            read or is of another size, the board is symmetric or found in none of the images.
    """
    if board.symmetric:
        raise DataError(f"--board {board.text}: a checkerboard with both corner counts odd or both even looks the "
                        "same turned by half a turn, so the corners' order cannot be told; use one with one count "
                        "odd and the other even, or a ChArUco board")
    header, rows = _joints_table(joints)
    pairs = _paired(header, rows, folder, joints)
    kept, skipped, partial, size = [], [], [], None
    for row, path in pairs:
        image = read_grey(path)
        if size is None:
            size = (image.shape[1], image.shape[0])
        elif (image.shape[1], image.shape[0]) != size:
            raise DataError(f"{path}: {image.shape[1]}x{image.shape[0]} pixels, the images before it {size[0]}x"
                            f"{size[1]}: one camera takes images of one size")
        found, name = detect_board(board, image), os.path.relpath(path, folder)
        if not found.usable:
            skipped.append((name, found.reason))
            continue
        if found.reason:
            partial.append((name, found.reason))
        kept.append((row, name, found.pixels))
    if not kept:
        raise DataError(f"{folder}: board {board.text} is found in none of the {len(pairs)} images "
                        f"({skipped[0][0]}: {skipped[0][1]}); is it the board in the images?")
    columns = [c for c in header if c != "image"]
    table = _table_bytes(header, columns, kept, board.n_points)
    return ImageImport(table, board, size, len(kept), tuple(skipped), tuple(partial), tuple(p for _, p in pairs))


def _joints_table(path) -> tuple[list[str], list[dict[str, str]]]:
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            records = [r for r in csv.reader(f) if any(c.strip() for c in r)]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise DataError(f"{path}: cannot read the joints table ({getattr(exc, 'strerror', None) or exc})") from None
    if len(records) < 2:
        raise DataError(f"{path}: a joints table holds a header and one row per image")
    header = [c.strip() for c in records[0]]
    if len(set(header)) != len(header) or not all(header):
        raise DataError(f"{path}, line 1: column names must be given and different")
    taken = [c for c in header if c in (SOURCE_COLUMN, "u", "v") or (c[:1] in "uv" and c[1:].isdigit())]
    if taken:
        raise DataError(f"{path}, line 1: column '{taken[0]}' is one the pixel table writes")
    rows = []
    for line, record in enumerate(records[1:], start=2):
        if len(record) != len(header):
            raise DataError(f"{path}, line {line}: {len(record)} cells, expected {len(header)}")
        rows.append(dict(zip(header, (c.strip() for c in record))))
    return header, rows


def _paired(header, rows, folder, joints) -> list[tuple[dict[str, str], Path]]:
    """Each joints row with its image: by the ``image`` column, else by the order of the folder's image names."""
    if not Path(folder).is_dir():
        raise DataError(f"{folder}: no such folder of images")
    if "image" not in header:
        files = image_files(folder)
        if len(rows) != len(files):
            raise DataError(f"{joints}: {len(rows)} rows but {len(files)} images in {folder}; without an 'image' "
                            "column, each row goes with one image, in the order of their names")
        return list(zip(rows, files))
    out = []
    for line, row in enumerate(rows, start=2):
        path = Path(folder) / row["image"]
        if not row["image"] or not path.is_file():
            raise DataError(f"{joints}, line {line}, column 'image': no image {path}")
        out.append((row, path))
    return out


def _table_bytes(header, columns, kept, n_points: int) -> bytes:
    text = io.StringIO(newline="")
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow([*columns, SOURCE_COLUMN, *(f"{a}{j + 1}" for j in range(n_points) for a in "uv")])
    for row, name, pixels in kept:
        cells = ["" if not np.isfinite(v) else repr(float(v)) for v in pixels.reshape(-1)]
        writer.writerow([*(row[c] for c in columns), name, *cells])
    return text.getvalue().encode("utf-8")


def import_bag_images(bag, joints_topic: str, image_topic: str, board: Board, settings=None):
    """``pincal import-bag --images``: one row per still phase of the joints, with the image taken in it.

    The still phases are :func:`~pincal.campaigns.still_phases.still_rows`'s,
    with the images' times as the measurement (matched within its tolerance);
    each phase's image is the one nearest its middle, and the board is
    detected in it. Returns the :class:`ImageImport` (its table with the
    recorded joints, a ``t`` column, ``source_image`` naming the topic and
    image number, and the pixels) and the still rows (what was dropped and why).
    """
    from pincal.campaigns.still_phases import StillSettings, still_rows
    from pincal.io.bag_images import bag_images, read_bag_images

    settings = settings or StillSettings()
    found = read_bag_images(bag, joints_topic, image_topic)
    rows = still_rows(found.recording, settings)
    if rows.n_rows == 0:
        reasons = sorted({d.reason for d in rows.dropped})
        why = "; ".join(reasons[:3]) or "the joints never stood still"
        raise DataError(f"{bag}: no still phase gave a row ({why})")
    chosen = []
    for phase in rows.phases:
        inside = np.flatnonzero((found.times >= phase.start + settings.tolerance)
                                & (found.times <= phase.end - settings.tolerance))
        chosen.append(int(inside[np.argmin(np.abs(found.times[inside] - phase.time))]))
    images = bag_images(bag, image_topic, chosen)
    kept, skipped, partial, size = [], [], [], None
    header = [*rows.joint_names, "t"]
    for k, (phase, q, index) in enumerate(zip(rows.phases, rows.joint_positions, chosen)):
        image, name = images[index], f"{image_topic}#{index + 1}"
        if size is not None and (image.shape[1], image.shape[0]) != size:
            raise DataError(f"{bag}: {name} is {image.shape[1]}x{image.shape[0]} pixels, the images before it "
                            f"{size[0]}x{size[1]}: one camera takes images of one size")
        size = (image.shape[1], image.shape[0])
        detection = detect_board(board, image)
        if not detection.usable:
            skipped.append((f"{name} (still phase at {phase.time:.2f} s)", detection.reason))
            continue
        if detection.reason:
            partial.append((name, detection.reason))
        cells = {**{n: repr(float(v)) for n, v in zip(rows.joint_names, q)}, "t": repr(round(phase.time, 6))}
        kept.append((cells, name, detection.pixels))
    if not kept:
        first = skipped[0] if skipped else ("", "no still phase with an image")
        raise DataError(f"{bag}: board {board.text} is found in none of the still phases' images ({first[0]}: "
                        f"{first[1]}); is it the board in the images?")
    result = ImageImport(_table_bytes(header, header, kept, board.n_points), board, size, len(kept), tuple(skipped),
                         tuple(partial))
    return result, rows
