"""The calibration as a file: the ``model`` section of the report that ``pincal calibrate`` writes.

``pincal compensate``, ``pincal dh`` and ``pincal validate`` take that
report (``REPORT.json``) as their CALIBRATION input. Its ``model`` section
holds all that is needed to rebuild both models without refitting:

=====================  ======================================================================
key                    meaning
=====================  ======================================================================
``format``             1 (this layout)
``robot``              the robot as given to ``pincal calibrate`` (path or name)
``urdf``               absolute path of the nominal URDF the calibration started from
``urdf_sha256``        SHA-256 of that file's bytes (a changed file is refused); for a xacro, of
                       its expansion (a change in an included file is refused too)
``xacro``              (a xacro robot only) ``arguments`` (NAME -> VALUE, in the order given) and
                       ``package_dirs``: how ``urdf`` was expanded
``tool_frame``         the tool frame; the chain is every movable joint from the root to it
``chain``              the chain joints' names, root to tool
``joint_placements``   per chain joint, its calibrated Pinocchio placement (4x4, parent joint
                       frame -> joint frame, metres), encoder offsets folded in
``encoder_offsets``    per chain joint, the folded encoder offset [rad] / [m]
``joint_correction``   the configuration-dependent joint correction, ``{"kind": "none"}`` for a
                       geometric calibration (model angle = reading + correction(reading)), or
                       ``{"kind": "joint-errors", "formula", "units", "models", "joints"}``
``calibrated``         ``base_placement`` (4x4, URDF root in the measurement frame),
                       ``tool_points`` (K x [x, y, z] in the tool frame), ``tool_placement``
                       (4x4 measured frame in the tool frame, or null)
``nominal``            the same for the nominal model's best base and tool fit
``geometry_alone``     with a joint correction: the geometry that is best without it (what
                       the URDF, DH table and UR file hold), ``joint_placements``,
                       ``encoder_offsets`` and ``calibrated`` as above; absent otherwise
=====================  ======================================================================

The keys above ``geometry_alone`` are the whole model: its geometry is
exact only with its joint correction, and ``compensate`` and ``validate``
use them together. ``holds`` says so in the file.

Numbers are written with Python's shortest round-trip repr, so a model read
back is the model written, bit for bit.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np
import pinocchio as pin

from pincal.use.calibrated import CalibratedRobot, ModelFit
from pincal.errors import DataError, PincalError
from pincal.model.joint_correction import NoCorrection, correction_from_document
from pincal.io.guarded import read_bytes

FORMAT = 1
#: What the whole model's keys hold, said in the file.
WHOLE_MODEL_HOLDS = (
    "the whole model: joint_placements and encoder_offsets with joint_correction, exact only together "
    "(compensate and validate use them so); geometry_alone holds the geometry best used without the correction "
    "(the URDF, DH table and UR file of this calibration hold that one)"
)
#: What the ``geometry_alone`` section holds.
GEOMETRY_ALONE_HOLDS = (
    "the geometric calibration of the same rows (fitted without joint errors): the geometry that predicts best "
    "when used alone, as the calibrated URDF, pincal dh and --ur-yaml give it; never apply the joint correction to it"
)
#: A stored rotation must be orthonormal to this (it was written from one, to 1e-16).
_ORTHONORMAL = 1e-9


def calibration_document(calibrated: CalibratedRobot) -> dict:
    """The ``model`` section of the report for ``calibrated``."""
    robot = calibrated.robot
    document = {
        "format": FORMAT,
        "robot": robot.source,
        "urdf": str(Path(robot.urdf_path).resolve()),
        "urdf_sha256": hashlib.sha256(robot.urdf.data).hexdigest(),  # the bytes the model was built from
        **_xacro_document(robot),
        "tool_frame": robot.tool_frame,
        "chain": list(robot.joint_names),
        "joint_placements": [p.homogeneous.tolist() for p in calibrated.joint_placements],
        "encoder_offsets": [float(v) for v in calibrated.encoder_offsets],
        "joint_correction": calibrated.correction.as_document(),
        "calibrated": _fit_document(calibrated.calibrated),
        "nominal": _fit_document(calibrated.nominal),
    }
    alone = calibrated.geometry_alone
    if alone is not None:
        document["holds"] = WHOLE_MODEL_HOLDS
        document["geometry_alone"] = {
            "holds": GEOMETRY_ALONE_HOLDS,
            "joint_placements": [p.homogeneous.tolist() for p in alone.joint_placements],
            "encoder_offsets": [float(v) for v in alone.encoder_offsets],
            "calibrated": _fit_document(alone.calibrated),
        }
    return document


def read_calibration(path: str | os.PathLike, urdf: str | os.PathLike | None = None) -> CalibratedRobot:
    """The calibrated robot stored in a ``pincal calibrate`` report.

    Args:
        path: The report (JSON) that ``pincal calibrate`` wrote.
        urdf: The nominal URDF, if it is no longer where the report says
            (it must be the same file: its SHA-256 is checked).

    Raises:
        DataError: The file is not such a report, or is damaged, or the
            nominal URDF is missing or has changed.
    """
    from pincal.model.robot import load_robot

    source = os.fsdecode(path)
    document = _model_section(_read_json(source), source)
    where = f"{source}, 'model'"
    urdf_path = Path(urdf) if urdf is not None else Path(_field(document, "urdf", str, where))
    if not urdf_path.is_file():
        raise DataError(f"{where}: the nominal URDF {urdf_path} does not exist (give its new place with --urdf)")
    sha256 = _field(document, "urdf_sha256", str, where)
    xacro_args, package_dirs = _xacro_expansion(document, where)
    try:
        robot = load_robot(urdf_path, _field(document, "tool_frame", str, where), xacro_args=xacro_args,
                           package_dirs=package_dirs)
    except PincalError as exc:
        raise DataError(f"{where}: {exc}") from None
    if hashlib.sha256(robot.urdf.data).hexdigest() != sha256:  # the bytes the model was built from
        raise DataError(f"{where}: the nominal URDF {urdf_path} is not the file the calibration started from "
                        "(its SHA-256 differs)")
    robot = _as_given(robot, document)
    chain = _field(document, "chain", list, where)
    if tuple(chain) != robot.joint_names:
        raise DataError(f"{where}: the chain {chain} is not the URDF's chain {list(robot.joint_names)}")
    placements = _placements(document, "joint_placements", len(chain), where)
    offsets = _numbers(document, "encoder_offsets", len(chain), where)
    correction = correction_from_document(document.get("joint_correction"), robot, where)
    nominal = _fit(document, "nominal", where)
    return CalibratedRobot(
        robot=robot,
        joint_placements=tuple(placements),
        encoder_offsets=offsets,
        correction=correction,
        calibrated=_fit(document, "calibrated", where),
        nominal=nominal,
        geometry_alone=_geometry_alone(document, robot, nominal, where),
    )


def _geometry_alone(document: dict, robot, nominal: ModelFit, where: str) -> CalibratedRobot | None:
    """The ``geometry_alone`` section as a calibrated robot without correction (None where the file has none)."""
    if "geometry_alone" not in document:
        return None
    section = _field(document, "geometry_alone", dict, where)
    at = f"{where}, 'geometry_alone'"
    count = len(robot.joint_names)
    return CalibratedRobot(
        robot=robot,
        joint_placements=tuple(_placements(section, "joint_placements", count, at)),
        encoder_offsets=_numbers(section, "encoder_offsets", count, at),
        correction=NoCorrection(),
        calibrated=_fit(section, "calibrated", at),
        nominal=nominal,
    )


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _as_given(robot, document: dict):
    """The robot named as the user named it at calibration (for messages and reports)."""
    from dataclasses import replace

    given = document.get("robot")
    return replace(robot, source=given) if isinstance(given, str) else robot


def _xacro_document(robot) -> dict:
    """The ``xacro`` key of a robot expanded from xacro (none for a URDF)."""
    if robot.xacro is None:
        return {}
    return {"xacro": {"arguments": dict(robot.xacro.arguments), "package_dirs": [str(d) for d in robot.xacro.package_dirs]}}


def _xacro_expansion(document: dict, where: str) -> tuple[list[tuple[str, str]], list[str]]:
    """The xacro arguments and package folders the calibration's robot was expanded with."""
    block = document.get("xacro")
    if block is None:
        return [], []
    arguments, dirs = (block.get(k) if isinstance(block, dict) else None for k in ("arguments", "package_dirs"))
    if not (isinstance(arguments, dict) and all(isinstance(v, str) for v in arguments.values())
            and isinstance(dirs, list) and all(isinstance(d, str) for d in dirs)):
        raise DataError(f"{where}: 'xacro' must hold 'arguments' (names to strings) and 'package_dirs' (strings)")
    return list(arguments.items()), dirs


def _fit_document(fit: ModelFit) -> dict:
    return {
        "base_placement": fit.base_placement.homogeneous.tolist(),
        "tool_points": np.asarray(fit.tool_points, dtype=float).tolist(),
        "tool_placement": None if fit.tool_placement is None else fit.tool_placement.homogeneous.tolist(),
    }


def _read_json(source: str) -> dict:
    try:
        text = read_bytes(source, source, "calibration").decode("utf-8")
    except UnicodeDecodeError:
        raise DataError(f"{source}: not a calibration report (not UTF-8 text)") from None
    try:
        document = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DataError(f"{source}, line {exc.lineno}: not a calibration report (invalid JSON: {exc.msg})") from None
    except (ValueError, RecursionError) as exc:  # a 5,000-digit integer, arrays nested thousands deep
        reason = "nested too deeply" if isinstance(exc, RecursionError) else str(exc).split(";")[0][:80]
        raise DataError(f"{source}: not a calibration report ({reason})") from None
    if not isinstance(document, dict):
        raise DataError(f"{source}: not a calibration report (a JSON object is expected)")
    return document


def _model_section(document: dict, source: str) -> dict:
    model = document.get("model")
    if model is None:
        raise DataError(f"{source}: no 'model' section: not a report of pincal calibrate, or one written before "
                        "compensation existed (calibrate again to get one)")
    if not isinstance(model, dict) or model.get("format") != FORMAT:
        found = model.get("format") if isinstance(model, dict) else type(model).__name__
        raise DataError(f"{source}, 'model': format {found!r} is not one this pincal reads ({FORMAT})")
    return model


def _field(document: dict, key: str, kind: type, where: str):
    value = document.get(key)
    if not isinstance(value, kind):
        raise DataError(f"{where}: '{key}' is missing or not a {kind.__name__}")
    return value


def _array(value, shape: tuple[int, ...], where: str) -> np.ndarray:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        array = np.zeros(0)
    if array.shape != shape or not np.all(np.isfinite(array)):
        raise DataError(f"{where}: expected {' x '.join(map(str, shape))} finite numbers")
    return array


def _placement(value, where: str) -> pin.SE3:
    matrix = _array(value, (4, 4), where)
    rotation = matrix[:3, :3]
    if np.abs(rotation.T @ rotation - np.eye(3)).max() > _ORTHONORMAL or np.linalg.det(rotation) < 0 or \
            np.abs(matrix[3] - [0, 0, 0, 1]).max() > 0:
        raise DataError(f"{where}: not a rigid transform (rotation not orthonormal, or last row not 0 0 0 1)")
    return pin.SE3(rotation, matrix[:3, 3])


def _placements(document: dict, key: str, count: int, where: str) -> list[pin.SE3]:
    values = _field(document, key, list, where)
    if len(values) != count:
        raise DataError(f"{where}: '{key}' has {len(values)} entries for {count} chain joints")
    return [_placement(v, f"{where}, '{key}'[{k}]") for k, v in enumerate(values)]


def _numbers(document: dict, key: str, count: int, where: str) -> np.ndarray:
    return _array(_field(document, key, list, where), (count,), f"{where}, '{key}'")


def _fit(document: dict, key: str, where: str) -> ModelFit:
    fit = _field(document, key, dict, where)
    at = f"{where}, '{key}'"
    points = _field(fit, "tool_points", list, at)
    tool = fit.get("tool_placement")
    return ModelFit(
        base_placement=_placement(fit.get("base_placement"), f"{at}, 'base_placement'"),
        tool_points=_array(points, (len(points), 3), f"{at}, 'tool_points'"),
        tool_placement=None if tool is None else _placement(tool, f"{at}, 'tool_placement'"),
    )
