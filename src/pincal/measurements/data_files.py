"""The ``--data`` files of a calibration: each with its own options, read into measurement models.

``--data PATH[:KEY=VALUE[,KEY=VALUE...]]``, keys:

- ``noise=SIGMA`` [m]: the file's noise (default ``--noise``);
- ``lever=L`` [m]: what one radian of its orientation errors weighs (default ``--lever``);
- ``session=NAME``: its session (default: the file's name without its extension),
  unless the file has a ``session`` column;
- ``pose-direction=frame-in-instrument|instrument-in-frame`` (default ``--pose-direction``);
- ``units=m|mm``, ``angles=rad|deg``: how its lengths and angles are written (default ``--units``, ``--angles``);
- ``arcsec=S``: the noise of one bearing angle (``hz``, ``zenith`` columns) in arc seconds (default 5);
- image rows (``u``, ``v`` columns, or an ``image`` column naming image files): ``camera=FILE`` (ROS
  camera_info YAML or a simple file, see :mod:`pincal.measurements.camera_file`), the target
  ``board=COLUMNSxROWSxSQUARE`` or ``board=charuco:COLUMNSxROWSxSQUARExMARKER:DICT`` (:mod:`pincal.io.boards`) or
  ``target=FILE.csv`` (see :mod:`pincal.measurements.target_file`), ``mount=fixed|wrist`` (default fixed),
  ``px=S``, the noise of one pixel coordinate (default 0.5), ``intrinsics=fixed|prior|free`` (default: ``prior``
  with a camera file, ``free`` without, started by OpenCV's calibration), ``size=WIDTHxHEIGHT`` (the images'
  size [px], for u, v columns without a camera file), ``distortion=plumb_bob|rational`` and ``prior-px=S``
  (:mod:`pincal.measurements.intrinsics`).

The options start after the first ``:`` that is followed by a key and ``=``
(a ChArUco board's name holds colons of its own).
"""

from __future__ import annotations

import math
from pathlib import Path

from pincal.records import dataclass
from pincal.errors import DataError, PincalError
from pincal.io.units import ARCSEC, Units
from pincal.measurements.from_table import ReadOptions
from pincal.measurements.vocabulary import POSE_DIRECTIONS

_KEYS = ("noise", "lever", "session", "pose-direction", "units", "angles", "arcsec", "px", "camera", "board",
         "target", "mount", "intrinsics", "size", "distortion", "prior-px")


@dataclass(frozen=True)
class DataFile:
    """One ``--data`` file and how to read it.

    Attributes:
        path: The file.
        options: Noise, lever, session and pose direction of its rows.
        named: True if its session was named (``session=``), not taken from the file name.
        units: How its lengths and angles are written.
        inputs: The other files it names (camera, target), which no output may overwrite.
    """

    path: str
    options: ReadOptions
    named: bool
    units: Units = Units()
    inputs: tuple[str, ...] = ()


def parse_data_argument(text: str, noise: float, lever: float, pose_direction: str, units: Units = Units()) -> DataFile:
    """A ``--data`` argument, with the global flags' values as defaults (one ``error:`` line if malformed)."""
    path, options = text, {}
    head, tail = _split_options(text)
    if tail is not None:
        path = head
        for item in tail.split(","):
            key, equals, value = item.partition("=")
            key = key.strip()
            if not equals or key not in _KEYS:
                raise PincalError(f"--data {text}: unknown option '{item}' (options: {', '.join(k + '=' for k in _KEYS)})")
            if key in options:
                raise PincalError(f"--data {text}: option '{key}' given twice")
            options[key] = value.strip()
    if not path:
        raise PincalError(f"--data {text}: no file name before the options")
    values = {
        "sigma": _length(options.get("noise"), noise, "noise", text),
        "lever": _length(options.get("lever"), lever, "lever", text),
        "session": options.get("session") or Path(path).stem,
        "pose_direction": options.get("pose-direction", pose_direction),
    }
    if "arcsec" in options:
        values["angle_sigma"] = _positive(options["arcsec"], "arcsec", "arc seconds", text) * ARCSEC
    values.update(_image_options(options, text))
    if "session" in options and not options["session"]:
        raise PincalError(f"--data {text}: empty session name")
    if values["pose_direction"] not in POSE_DIRECTIONS:
        raise PincalError(f"--data {text}: pose-direction must be {' or '.join(POSE_DIRECTIONS)}, "
                          f"not '{values['pose_direction']}'")
    try:
        read = ReadOptions(**values)
    except DataError as exc:
        raise PincalError(f"--data {text}: {exc}") from None
    written = Units(options.get("units", units.length), options.get("angles", units.angle))
    for key, value, allowed in (("units", written.length, ("m", "mm")), ("angles", written.angle, ("rad", "deg"))):
        if value not in allowed:
            raise PincalError(f"--data {text}: {key} must be {' or '.join(allowed)}, not '{value}'")
    return DataFile(path, read, "session" in options, written,
                    tuple(options[k] for k in ("camera", "target") if k in options))


def _split_options(text: str) -> tuple[str, str | None]:
    """The file name and the options after the first ``:`` followed by ``KEY=`` (None: no options)."""
    for at in (i for i, c in enumerate(text) if c == ":"):
        key = text[at + 1 :].partition("=")[0].strip()
        if "=" in text[at + 1 :] and (key in _KEYS or ("," not in key and ":" not in key and at == text.rfind(":"))):
            return text[:at], text[at + 1 :]
    return text, None


def check_sessions(files: list[DataFile]) -> None:
    """Refuse two files whose sessions both come from the same file name (they were meant apart, or named)."""
    seen: dict[str, str] = {}
    for f in files:
        if f.named:
            continue
        if f.options.session in seen:
            raise PincalError(f"--data {seen[f.options.session]} and {f.path} would both be session "
                              f"'{f.options.session}': give each its session (:session=NAME; the same name for one)")
        seen[f.options.session] = f.path


def _image_options(options: dict[str, str], argument: str) -> dict:
    """The camera, target, mount and pixel noise of image rows, read from their files."""
    out: dict = {}
    if not {"camera", "board", "target", "mount", "px", "intrinsics", "prior-px", "size", "distortion"} & options.keys():
        return out  # no image rows: their file readers (YAML) are not imported
    from pincal.io.boards import parse_board
    from pincal.measurements.camera_file import read_camera
    from pincal.measurements.target_file import read_target

    if "board" in options and "target" in options:
        raise PincalError(f"--data {argument}: give the target as board= or as target=, not both")
    try:
        if "camera" in options:
            out["camera"] = read_camera(options["camera"])
        if "board" in options:
            out["board"] = parse_board(options["board"])
            out["target"] = out["board"].layout()
        if "target" in options:
            out["target"] = read_target(options["target"])
    except DataError as exc:
        raise PincalError(f"--data {argument}: {exc}") from None
    for key, name in (("mount", "mount"), ("intrinsics", "intrinsics")):
        if key in options:
            out[name] = options[key]
    if "px" in options:
        out["pixel_sigma"] = _positive(options["px"], "px", "pixels", argument)
    if "prior-px" in options:
        out["prior_px"] = _positive(options["prior-px"], "prior-px", "pixels", argument)
    if "size" in options:
        out["image_size"] = _image_size(options["size"], argument)
    if options.get("distortion", "plumb_bob") not in ("plumb_bob", "rational"):
        raise PincalError(f"--data {argument}: distortion must be plumb_bob or rational, not '{options['distortion']}'")
    out["rational"] = options.get("distortion") == "rational"
    camera = out.get("camera")
    if camera is not None and out.get("image_size") and camera.width and (camera.width, camera.height) != \
            out["image_size"]:
        raise PincalError(f"--data {argument}: the camera file {options['camera']} is of {camera.width}x"
                          f"{camera.height} images, not {'x'.join(map(str, out['image_size']))} (size=)")
    return out


def _image_size(text: str, argument: str) -> tuple[int, int]:
    width, _, height = text.partition("x")
    if not (width.isdigit() and height.isdigit() and int(width) > 0 and int(height) > 0):
        raise PincalError(f"--data {argument}: size takes WIDTHxHEIGHT in pixels (e.g. 1280x1024), not '{text}'")
    return int(width), int(height)


def _length(text: str | None, default: float, what: str, argument: str) -> float:
    return default if text is None else _positive(text, what, "metres", argument)


def _positive(text: str, what: str, unit: str, argument: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise PincalError(f"--data {argument}: {what} must be a positive number of {unit}, not '{text}'")
    return value


@dataclass(frozen=True, eq=False)
class Campaign:
    """What the ``--data`` files hold: their tables and the models made of them.

    Attributes:
        tables: One table per file, in order.
        parts: The measurement models, each with its file and the lines of its rows.
        notes: Columns ignored, per file, and images where a board is seen in part (for stderr).
        warnings: What looks suspicious in the data, and the images skipped (for stderr and the report).
        images: What detecting the board found, per file that names images
            (:class:`~pincal.measurements.image_files.ImageDetections`).
    """

    tables: tuple
    parts: tuple
    notes: tuple[str, ...]
    warnings: tuple[str, ...]
    images: tuple = ()

    @property
    def models(self) -> list:
        return [part.model for part in self.parts]


def load_campaign(robot, files: list[DataFile], known_lengths: dict[str, float] | None = None,
                  force: bool = False) -> Campaign:
    """Read every file, check them together (units, points, sessions), and make their measurement models.

    Each file is converted from its units; what still looks like the wrong
    unit (in a file, or between files and flags) is refused unless
    ``force``, and then only warned of.
    """
    from pincal.io.measurements_csv import read_measurements
    from pincal.measurements.checks import check_parts, check_units, data_warnings, substance_problems
    from pincal.measurements.from_table import parts_from_table
    from dataclasses import replace

    check_sessions(files)
    tables, parts, notes, warnings, images = [], [], [], [], []
    for f in files:
        table = f.units.to_si(robot, read_measurements(f.path, robot.joint_names, rpy_unit=f.units.angle_scale))
        options = f.options
        if table.images is not None:  # the board detected in each row's image: the pixels of image rows
            from pincal.measurements.image_files import detect_in_table

            table, detections = detect_in_table(table, options.board, *_size_told(options))
            options = replace(options, image_size=detections.size)
            skipped, partial = detections.messages()
            warnings += skipped
            notes += partial
            images.append(detections)
        ignored = table.ignored_columns + (("payload",) if table.payload is not None and not f.options.payload else ())
        if ignored:
            notes.append(f"ignoring columns {', '.join(ignored)} of {f.path}")
        wrong = substance_problems(robot, table)
        if wrong and not force:
            raise PincalError(f"{wrong[0]}, or --force to read the file as it is")
        warnings += wrong + data_warnings(robot, table)
        tables.append(table)
        parts += parts_from_table(table, options)
    if not force:
        check_units(robot, tables, known_lengths)
    check_parts(parts)
    return Campaign(tuple(tables), tuple(parts), tuple(notes), tuple(warnings), tuple(images))


def _size_told(options: ReadOptions) -> tuple[tuple[int, int] | None, str]:
    """The size the file's images must have, and who says so (its camera file, its size= option), if known."""
    camera = options.camera  # (a camera file and size= that disagree are refused with the options)
    if camera is not None and camera.width:
        return (camera.width, camera.height), "the camera file's images are"
    return options.image_size, "size= says"
