"""Image files in: grey images as OpenCV reads them (PNG, JPEG, TIFF, BMP, PGM, ...), and image folders.

Colour images are turned grey (OpenCV's weights); 16-bit images are scaled
to 8 bits over their own range, since corner detection works on 8-bit grey.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path

import numpy as np

from pincal.errors import DataError
from pincal.io.guarded import c_stderr_captured, read_bytes

#: File name endings taken as images when a folder is listed.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".pgm", ".ppm", ".webp")
#: Pixels an image may declare before it is decoded (the largest industrial sensors have about 150 million): a
#: small file can declare billions, and the decoder would allocate them first.
MAX_PIXELS = 250_000_000


def read_grey(path: str | os.PathLike) -> np.ndarray:
    """(height, width) uint8 grey image of the file ``path`` (a :class:`DataError` naming it if unreadable)."""
    return decode_grey(read_bytes(path, str(path), "image"), str(path))


def opencv():
    """OpenCV, its own log lines silenced (a broken file's decoder writes to stderr; pincal says what is wrong)."""
    import cv2

    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    return cv2


def decode_grey(data: bytes, source: str) -> np.ndarray:
    """(height, width) uint8 grey image of an encoded image (PNG, JPEG, ...) held in ``data``."""
    declared = declared_size(data)
    if declared is not None and declared[0] * declared[1] > MAX_PIXELS:
        raise DataError(f"{source}: declares {declared[0]}x{declared[1]} pixels, more than {MAX_PIXELS:,} (not a "
                        "camera image)")
    cv2 = opencv()
    with c_stderr_captured() as decoder_said:  # libpng and libjpeg print their complaints on fd 2
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED) if data else None
    if image is None or image.size == 0:
        why = "; ".join(line.strip() for line in decoder_said().splitlines() if line.strip())[:200]
        raise DataError(f"{source}: not an image OpenCV can read (PNG, JPEG, TIFF, BMP, PGM, ...)"
                        + (f": {why}" if why else ""))
    return as_grey(image, source)


def declared_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) a PNG or JPEG header declares, read before decoding; None for other formats."""
    if data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) >= 24 and data[12:16] == b"IHDR":
        width, height = struct.unpack(">II", data[16:24])
        return width, height
    if data[:2] != b"\xff\xd8":
        return None
    at = 2
    while at + 9 <= len(data) and data[at] == 0xFF:  # JPEG segments up to the frame header (SOFn)
        marker, length = data[at + 1], struct.unpack(">H", data[at + 2:at + 4])[0]
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            height, width = struct.unpack(">HH", data[at + 5:at + 9])
            return width, height
        at += 2 + length
    return None


def as_grey(image: np.ndarray, source: str) -> np.ndarray:
    """A decoded image (grey, BGR or BGRA; 8 or 16 bits) as 8-bit grey."""
    import cv2

    if image.ndim == 3 and image.shape[2] == 1:
        image = image[..., 0]
    if image.ndim == 3:
        code = {3: cv2.COLOR_BGR2GRAY, 4: cv2.COLOR_BGRA2GRAY}.get(image.shape[2])
        if code is None:
            raise DataError(f"{source}: an image of {image.shape[2]} channels (grey, colour or colour with alpha "
                            "are read)")
        image = cv2.cvtColor(image, code)
    if image.ndim != 2:
        raise DataError(f"{source}: not a two-dimensional image")
    if image.dtype != np.uint8:
        values = image.astype(np.float64)
        low, high = float(values.min()), float(values.max())
        image = np.zeros(image.shape, np.uint8) if high <= low else \
            np.round((values - low) * (255.0 / (high - low))).astype(np.uint8)
    return np.ascontiguousarray(image)


def image_files(folder: str | os.PathLike) -> list[Path]:
    """The image files of ``folder`` (by their endings), sorted by name."""
    path = Path(folder)
    if not path.is_dir():
        raise DataError(f"{folder}: no such folder of images")
    files = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise DataError(f"{folder}: no image files in it ({', '.join(IMAGE_SUFFIXES)})")
    return files
