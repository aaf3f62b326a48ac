"""UR calibration files: ur_calibration's kinematics YAML (read and written) and a controller's calibration.conf.

Angles are converted only here, at the file boundary (:data:`pincal.ur.model.ANGLE_CONVENTIONS`);
everything else keeps rotation matrices.
"""

from __future__ import annotations

import hashlib
import math
import re
from pathlib import Path

import numpy as np

from pincal.errors import DataError
from pincal.io.csv_checks import MAX_MAGNITUDE
from pincal.io.files import write_atomically
from pincal.io.safe_yaml import shown
from pincal.io.urdf_export import rotation_to_rpy
from pincal.transforms import se3
from pincal.ur.model import ANGLE_CONVENTIONS, DH_DELTAS, SEGMENT_KEYS, SEGMENTS, URKinematics

def read_ur_yaml(path: str | Path, convention: str = "as_written") -> URKinematics:
    """Read a ur_calibration kinematics YAML (``kinematics: {shoulder: {x, y, z, roll, pitch, yaw}, ...}``).

    Args:
        path: The YAML file.
        convention: ``"as_written"`` (ur_calibration's meaning, ``R = Rx Ry Rz``)
            or ``"urdf"`` (how ur_description reads it, ``R = Rz Ry Rx``; use it
            for files written by :func:`write_ur_yaml`).

    Raises:
        DataError: The file is missing or not YAML, or a segment, key or number is missing or bad.
    """
    if convention not in ANGLE_CONVENTIONS:
        raise ValueError(f"convention must be one of {sorted(ANGLE_CONVENTIONS)}, not {convention!r}")
    data = _load_yaml(Path(path))
    kinematics = data.get("kinematics") if isinstance(data, dict) else None
    if not isinstance(kinematics, dict):
        raise DataError(f"{path}: no 'kinematics' mapping at the top level")
    compose = ANGLE_CONVENTIONS[convention]
    segments = {}
    for name in SEGMENTS:
        x, y, z, roll, pitch, yaw = _segment_values(kinematics, name, path)
        segments[name] = se3(compose(roll, pitch, yaw), (x, y, z))
    digest = kinematics.get("hash")
    return URKinematics(segments, None if digest is None else str(digest))


def _load_yaml(path: Path):
    from pincal.io.safe_yaml import load_yaml

    return load_yaml(path, "kinematics file")


def _segment_values(kinematics: dict, name: str, path) -> list[float]:
    segment = kinematics.get(name)
    if not isinstance(segment, dict):
        raise DataError(f"{path}: kinematics has no segment '{name}' (x, y, z, roll, pitch, yaw)")
    values = []
    for key in SEGMENT_KEYS:
        if key not in segment:
            raise DataError(f"{path}: kinematics.{name} has no '{key}'")
        values.append(_number(segment[key], f"{path}: kinematics.{name}.{key}"))
    return values


def _number(value, where: str) -> float:
    # PyYAML reads "1e-05" (no dot) as a string, though ur_calibration means a number.
    number = None
    try:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            number = float(value)
        elif isinstance(value, str):
            number = float(value)
    except (ValueError, OverflowError):
        pass
    if number is None or not math.isfinite(number):
        raise DataError(f"{where} = {shown(value)} is not a finite number")
    if abs(number) > MAX_MAGNITUDE:
        raise DataError(f"{where} = {shown(value)} is beyond any robot (magnitudes above {MAX_MAGNITUDE:g} are refused)")
    return number


def write_ur_yaml(kinematics: URKinematics, path: str | Path) -> None:
    """Write :func:`ur_yaml_bytes` of ``kinematics`` to ``path``, atomically."""
    write_atomically(path, ur_yaml_bytes(kinematics, str(path)))


def ur_yaml_bytes(kinematics: URKinematics, where: str = "kinematics YAML", note: str | None = None) -> bytes:
    """``kinematics`` as a kinematics YAML that ur_description turns into exactly these placements.

    The angles are each rotation's URDF rpy (``R = Rz(yaw) Ry(pitch) Rx(roll)``),
    as ur_description reads them, at full precision; read the file back with
    ``read_ur_yaml(path, convention="urdf")``. The key order is ur_calibration's;
    ``hash`` is ``calib_`` and a decimal digest of the values. ``where`` names the file in messages;
    ``note``, if given, is one more comment line (which geometry the file holds).

    Raises:
        DataError: A segment is missing, or the kinematics has a flange correction
            (a6 / alpha6 of a calibration.conf), which the format cannot hold.
    """
    if "flange" in kinematics.segments:
        raise DataError(f"{where}: a flange correction (calibration.conf a6/alpha6) has no place in a kinematics YAML")
    rows, values = [], []
    for name in SEGMENTS:
        if name not in kinematics.segments:
            raise DataError(f"{where}: cannot write kinematics without segment '{name}'")
        placement = kinematics.segments[name]
        numbers = [*np.asarray(placement.translation, float), *rotation_to_rpy(placement.rotation)]
        values += numbers
        rows.append(f"  {name}: {{" + ", ".join(f"{k}: {_yaml_float(v)}" for k, v in zip(SEGMENT_KEYS, numbers)) + "}")
    text = (
        "# Written by pincal for ur_description: roll, pitch, yaw are URDF rpy, R = Rz(yaw) Ry(pitch) Rx(roll).\n"
        + ("" if note is None else "# This file " + " ".join(note.split()) + ".\n")
        + "kinematics:\n" + "\n".join(rows) + f"\n  hash: {_digest(values)}\n"
    )
    return text.encode("utf-8")


def _yaml_float(value: float) -> str:
    """The shortest exact text of ``value`` that YAML 1.1 (PyYAML, xacro) also reads as a float."""
    if not math.isfinite(value):
        raise DataError(f"cannot write the non-finite value {value!r} into a kinematics YAML")
    text = repr(float(value) if value != 0 else 0.0)
    if "e" in text and "." not in text:
        text = text.replace("e", ".0e")
    return text


def _digest(values: list[float]) -> str:
    data = ",".join(_yaml_float(v) for v in values).encode("ascii")
    return "calib_" + str(int.from_bytes(hashlib.sha256(data).digest()[:8], "big"))


def read_calibration_conf(path: str | Path) -> dict[str, np.ndarray]:
    """The ``[mounting]`` deltas of a UR controller's ``calibration.conf``.

    Returns:
        ``delta_theta`` [rad], ``delta_a`` [m], ``delta_d`` [m], ``delta_alpha``
        [rad]: six values each, joints 1..6. Other keys and sections, comments
        (``#``, ``;``) and whitespace are ignored.

    Raises:
        DataError: The file is unreadable, has no [mounting] section, or a delta
            is missing, given twice, not six numbers.
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: cannot read: {getattr(exc, 'strerror', None) or exc}") from None
    section, seen, deltas = None, False, {}
    for number, raw in enumerate(text.splitlines(), start=1):
        line = re.split(r"[#;]", raw, maxsplit=1)[0].strip()
        header = re.fullmatch(r"\[\s*([^\]]*?)\s*\]", line)
        if header:
            section = header[1].lower()
            seen = seen or section == "mounting"
            continue
        key, equals, value = (part.strip() for part in line.partition("="))
        if section != "mounting" or not equals or key not in DH_DELTAS:
            continue
        if key in deltas:
            raise DataError(f"{path}:{number}: {key} is given twice in [mounting]")
        deltas[key] = _conf_vector(value, f"{path}:{number}: {key}")
    if not seen:
        raise DataError(f"{path}: no [mounting] section (is this a UR calibration.conf?)")
    for key in DH_DELTAS:
        if key not in deltas:
            raise DataError(f"{path}: [mounting] has no {key}")
    return deltas


def _conf_vector(text: str, where: str) -> np.ndarray:
    inner = re.fullmatch(r"\[(.*)\]", text)
    items = [v for v in re.split(r"[,\s]+", inner[1].strip()) if v] if inner else None
    if items is None:
        raise DataError(f"{where} = {text!r} is not a list [v1, ..., v6]")
    values = np.array([_number(v, where) for v in items])
    if values.size != 6:
        raise DataError(f"{where} has {values.size} values, expected 6")
    return values


__all__ = ["read_calibration_conf", "read_ur_yaml", "ur_yaml_bytes", "write_ur_yaml"]
