"""Universal Robots factory calibrations: ur_calibration YAML, calibration.conf, ur_description URDFs.

Frames, in ur_description's layout (tf_prefix ""), metres and radians:

- ``base_link`` is REP-103 aligned (x forward); ``base_link_inertia`` and
  ``base`` are both ``Rz(pi)`` from it and are the controller's *Base* frame,
  which is also frame 0 of UR's DH chain.
- Segment ``k`` (``shoulder``, ``upper_arm``, ``forearm``, ``wrist_1``,
  ``wrist_2``, ``wrist_3``) is the placement of joint ``k``'s frame in the
  child link frame of joint ``k - 1`` (``base_link_inertia`` for the
  shoulder): the ``<origin>`` of joint :data:`JOINTS` ``[k]``. Every joint
  turns about its frame's z axis.
- ``wrist_3_link`` coincides with ``tool0`` (the fixed flange and tool0
  rotations cancel) and with frame 6 of UR's DH chain: the flange.

Angles. ur_calibration writes each segment's ``roll, pitch, yaw`` from Eigen
``eulerAngles(0, 1, 2)``: ``R = Rx(roll) Ry(pitch) Rz(yaw)`` ("as_written").
ur_description reads the same three numbers as URDF rpy:
``R = Rz(yaw) Ry(pitch) Rx(roll)`` ("urdf"). The two differ by micrometres
to tens of micrometres at the flange for real calibrations; this module keeps
rotation matrices and converts angles only at the file boundary.
"""

from __future__ import annotations

import hashlib
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np
import pinocchio as pin

from pincal.catalogue import catalogue_urdf
from pincal.catalogue import ur_model as catalogue_ur_model
from pincal.errors import DataError, RobotError
from pincal.io.files import check_outputs, write_atomically
from pincal.io.safe_yaml import shown
from pincal.io.urdf_export import read_joint_origins, rotation_to_rpy, write_patched_urdf
from pincal.options import MAX_MAGNITUDE
from pincal.robot import Robot, load_robot
from pincal.transforms import rot_x, rot_y, rot_z

__all__ = [
    "FLANGE_JOINT",
    "JOINTS",
    "SEGMENTS",
    "UR_DH",
    "UR_MODELS",
    "URImport",
    "URKinematics",
    "apply_ur_calibration",
    "check_matches_model",
    "check_ur_layout",
    "closest_ur_model",
    "flange_pose",
    "import_ur",
    "load_ur_arm",
    "model_kinematics",
    "read_calibration_conf",
    "read_ur_yaml",
    "ur_calibration_origins",
    "ur_dh_kinematics",
    "ur_model_of",
    "ur_yaml_bytes",
    "write_ur_yaml",
]

UR_MODELS = ("ur3", "ur3e", "ur5", "ur5e", "ur10", "ur10e", "ur16e")
SEGMENTS = ("shoulder", "upper_arm", "forearm", "wrist_1", "wrist_2", "wrist_3")
#: ur_calibration segment -> the ur_description joint whose <origin> it is.
JOINTS = {
    "shoulder": "shoulder_pan_joint",
    "upper_arm": "shoulder_lift_joint",
    "forearm": "elbow_joint",
    "wrist_1": "wrist_1_joint",
    "wrist_2": "wrist_2_joint",
    "wrist_3": "wrist_3_joint",
}
#: Optional segment "flange" (DH frame 6 in wrist_3_link, only from calibration.conf with a6 or alpha6
#: non-zero) is applied to this fixed joint: origin = flange * the nominal rpy (0, -pi/2, -pi/2).
FLANGE_JOINT = "wrist_3-flange"
_FLANGE_ORIGIN = pin.SE3(pin.rpy.rpyToMatrix(0.0, -math.pi / 2.0, -math.pi / 2.0), np.zeros(3))
_KEYS = ("x", "y", "z", "roll", "pitch", "yaw")

#: UR's published DH parameters: d [m] and a [m] of joints 1..6 (theta offsets are 0).
UR_DH = {
    "ur3": ((0.1519, 0.0, 0.0, 0.11235, 0.08535, 0.0819), (0.0, -0.24365, -0.21325, 0.0, 0.0, 0.0)),
    "ur3e": ((0.15185, 0.0, 0.0, 0.13105, 0.08535, 0.0921), (0.0, -0.24355, -0.2132, 0.0, 0.0, 0.0)),
    "ur5": ((0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823), (0.0, -0.425, -0.39225, 0.0, 0.0, 0.0)),
    "ur5e": ((0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996), (0.0, -0.425, -0.3922, 0.0, 0.0, 0.0)),
    "ur10": ((0.1273, 0.0, 0.0, 0.163941, 0.1157, 0.0922), (0.0, -0.612, -0.5723, 0.0, 0.0, 0.0)),
    "ur10e": ((0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655), (0.0, -0.6127, -0.57155, 0.0, 0.0, 0.0)),
    "ur16e": ((0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655), (0.0, -0.4784, -0.36, 0.0, 0.0, 0.0)),
}
#: DH alpha [rad] of joints 1..6, the same for every model.
UR_DH_ALPHA = (math.pi / 2.0, 0.0, 0.0, math.pi / 2.0, -math.pi / 2.0, 0.0)
_DELTAS = ("delta_theta", "delta_a", "delta_d", "delta_alpha")

MODEL_TOLERANCE = 0.005  # [m] largest segment translation difference from the model's defaults
FLANGE_TOLERANCE = 0.020  # [m] largest flange position difference from the model's nominal flange
FLANGE_ANGLE_TOLERANCE = 0.1  # [rad] largest flange rotation difference from the nominal flange


@dataclass(frozen=True)
class URKinematics:
    """A UR arm's calibrated geometry in ur_description's segment layout.

    Attributes:
        segments: Segment name (:data:`SEGMENTS`, optionally ``"flange"``) ->
            placement, as truly meant: the joint frame in its parent link frame [m].
        hash: The calibration's ``hash`` entry, if any.
    """

    segments: dict[str, pin.SE3]
    hash: str | None = None


@dataclass(frozen=True)
class URImport:
    """What :func:`import_ur` wrote: the model checked, the file's hash and the joint origins."""

    model: str
    hash: str | None
    origins: dict[str, pin.SE3]


# --- rotations ---------------------------------------------------------------------------


_CONVENTIONS = {
    "as_written": lambda roll, pitch, yaw: rot_x(roll) @ rot_y(pitch) @ rot_z(yaw),
    "urdf": lambda roll, pitch, yaw: rot_z(yaw) @ rot_y(pitch) @ rot_x(roll),
}


def _se3(rotation: np.ndarray | None = None, translation=(0.0, 0.0, 0.0)) -> pin.SE3:
    return pin.SE3(np.eye(3) if rotation is None else rotation, np.asarray(translation, dtype=float))


# --- ur_calibration YAML -----------------------------------------------------------------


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
    if convention not in _CONVENTIONS:
        raise ValueError(f"convention must be one of {sorted(_CONVENTIONS)}, not {convention!r}")
    data = _load_yaml(Path(path))
    kinematics = data.get("kinematics") if isinstance(data, dict) else None
    if not isinstance(kinematics, dict):
        raise DataError(f"{path}: no 'kinematics' mapping at the top level")
    compose = _CONVENTIONS[convention]
    segments = {}
    for name in SEGMENTS:
        x, y, z, roll, pitch, yaw = _segment_values(kinematics, name, path)
        segments[name] = _se3(compose(roll, pitch, yaw), (x, y, z))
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
    for key in _KEYS:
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


def ur_yaml_bytes(kinematics: URKinematics, where: str = "kinematics YAML") -> bytes:
    """``kinematics`` as a kinematics YAML that ur_description turns into exactly these placements.

    The angles are each rotation's URDF rpy (``R = Rz(yaw) Ry(pitch) Rx(roll)``),
    as ur_description reads them, at full precision; read the file back with
    ``read_ur_yaml(path, convention="urdf")``. The key order is ur_calibration's;
    ``hash`` is ``calib_`` and a decimal digest of the values. ``where`` names the file in messages.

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
        rows.append(f"  {name}: {{" + ", ".join(f"{k}: {_yaml_float(v)}" for k, v in zip(_KEYS, numbers)) + "}")
    text = (
        "# Written by pincal for ur_description: roll, pitch, yaw are URDF rpy, R = Rz(yaw) Ry(pitch) Rx(roll).\n"
        "kinematics:\n" + "\n".join(rows) + f"\n  hash: {_digest(values)}\n"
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


# --- models and checks -------------------------------------------------------------------


@cache
def _default_origins(model: str) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    path = catalogue_urdf(f"ros_{model}") if model in UR_MODELS else None
    if path is None:
        raise RobotError(f"unknown UR model '{model}' (known: {', '.join(UR_MODELS)})")
    origins = read_joint_origins(path)
    return tuple((origins[JOINTS[s]].rotation.copy(), origins[JOINTS[s]].translation.copy()) for s in SEGMENTS)


def model_kinematics(model: str) -> URKinematics:
    """The default kinematics of a UR model (``robots/ros_<model>.urdf``, from UR's default_kinematics.yaml)."""
    return URKinematics({s: _se3(r, t) for s, (r, t) in zip(SEGMENTS, _default_origins(model))})


def _translation_deviation(kinematics: URKinematics, model: str) -> tuple[float, str]:
    """(largest segment translation difference [m], its segment) against the model's defaults."""
    nominal = model_kinematics(model).segments
    gaps = {s: float(np.linalg.norm(kinematics.segments[s].translation - nominal[s].translation)) for s in SEGMENTS}
    worst = max(gaps, key=gaps.get)
    return gaps[worst], worst


def closest_ur_model(kinematics: URKinematics) -> tuple[str, float]:
    """The UR model whose default segment translations are closest, and the largest difference [m]."""
    deviations = {m: _translation_deviation(kinematics, m)[0] for m in UR_MODELS}
    best = min(deviations, key=deviations.get)
    return best, deviations[best]


def ur_model_of(robot: Robot) -> str | None:
    """The UR model of a robot: ``ur_model`` in robots/defaults.json, else inferred from its URDF.

    Inference compares the URDF's six joint origins with each model's defaults
    and returns the closest model, or None if none is within 5 mm in every
    segment (or the URDF is not in ur_description's layout).
    """
    named = catalogue_ur_model(robot.source)
    if named is not None:
        return named
    try:
        origins = robot.urdf.joint_origins
        kinematics = URKinematics({s: origins[JOINTS[s]] for s in SEGMENTS})
    except (KeyError, RobotError):
        return None
    model, deviation = closest_ur_model(kinematics)
    return model if deviation <= MODEL_TOLERANCE else None


def check_matches_model(kinematics: URKinematics, model_name: str, source: str) -> None:
    """Refuse a calibration that is not of ``model_name`` or that is broken.

    Not of the model: a segment translation differs from the model's default by
    more than 5 mm. Broken: at the zero configuration or one of a dozen random
    ones, the flange (wrist_3_link) computed from ``kinematics`` is more than
    20 mm or 0.1 rad from the model's nominal flange.

    Raises:
        DataError: Naming ``source``, the model and the evidence.
    """
    deviation, worst = _translation_deviation(kinematics, model_name)
    if deviation > MODEL_TOLERANCE:
        closest, gap = closest_ur_model(kinematics)
        hint = f"; it looks like a {closest} ({gap * 1e3:.1f} mm)" if gap <= MODEL_TOLERANCE else ""
        raise DataError(
            f"{source}: not a {model_name} calibration: link lengths {_arm_lengths(kinematics)} m do not match "
            f"{model_name} ({_arm_lengths(model_kinematics(model_name))} m); segment {worst} is "
            f"{deviation * 1e3:.1f} mm off (limit {MODEL_TOLERANCE * 1e3:g} mm){hint}"
        )
    distance, angle = _flange_deviation(kinematics, model_name)
    if distance > FLANGE_TOLERANCE or angle > FLANGE_ANGLE_TOLERANCE:
        raise DataError(
            f"{source}: broken {model_name} calibration: its flange lands {distance * 1e3:.0f} mm and "
            f"{math.degrees(angle):.1f} deg from the nominal {model_name} flange (limits "
            f"{FLANGE_TOLERANCE * 1e3:g} mm, {math.degrees(FLANGE_ANGLE_TOLERANCE):.1f} deg); "
            "a joint origin is probably turned by about pi"
        )


def _arm_lengths(kinematics: URKinematics) -> str:
    """Upper arm / forearm lengths [m]: the in-plane lengths of the forearm and wrist_1 segments."""
    return "/".join(f"{np.linalg.norm(kinematics.segments[s].translation[:2]):.5g}" for s in ("forearm", "wrist_1"))


def flange_pose(kinematics: URKinematics, joint_positions: np.ndarray) -> pin.SE3:
    """Placement of the flange (wrist_3_link, = tool0) in base_link_inertia (UR's Base) at the given readings [rad]."""
    pose = pin.SE3.Identity()
    for name, q in zip(SEGMENTS, joint_positions):
        pose = pose * kinematics.segments[name] * _se3(rot_z(q))
    return pose * kinematics.segments.get("flange", pin.SE3.Identity())


def _flange_deviation(kinematics: URKinematics, model: str) -> tuple[float, float]:
    """Largest flange (position [m], rotation [rad]) difference from the nominal model, zero + random configurations."""
    nominal = model_kinematics(model)
    configurations = np.vstack([np.zeros(6), np.random.default_rng(0).uniform(-np.pi, np.pi, (12, 6))])
    distance = angle = 0.0
    for q in configurations:
        a, b = flange_pose(kinematics, q), flange_pose(nominal, q)
        distance = max(distance, float(np.linalg.norm(a.translation - b.translation)))
        angle = max(angle, float(np.linalg.norm(pin.log3(a.rotation.T @ b.rotation))))
    return distance, angle


# --- URDF --------------------------------------------------------------------------------


def check_ur_layout(robot: Robot) -> None:
    """Refuse a robot that is not in ur_description's layout (tf_prefix "").

    The six joints of :data:`JOINTS` must exist, turn about their frame's z
    axis and follow each other with no fixed joint in between.

    Raises:
        RobotError: Naming the URDF and the first joint that does not fit.
    """
    problem = _layout_problem(robot)
    if problem is not None:
        raise RobotError(f"{robot.urdf_path.name}: {problem}{_layout_hint(robot.source)}")


def _layout_problem(robot: Robot) -> str | None:
    """Why ``robot`` is not in ur_description's layout, or None if it is."""
    model = robot.model
    origins = robot.urdf.joint_origins
    previous = None
    for name in JOINTS.values():
        if not model.existJointName(name):
            return f"no joint '{name}': not ur_description's layout (tf_prefix \"\")"
        index = model.getJointId(name)
        if model.joints[index].shortname() not in ("JointModelRZ", "JointModelRUBZ"):
            return f"joint '{name}' does not turn about its frame's z axis (axis 0 0 1), as in ur_description"
        if previous is not None:
            if model.names[model.parents[index]] != previous:
                return f"joint '{name}' does not follow '{previous}' in the chain"
            if not model.jointPlacements[index].isApprox(origins[name], 1e-12):
                return f"a fixed joint sits between '{previous}' and '{name}'"
        previous = name
    return None


def _layout_hint(source: str) -> str:
    """Which shipped robot to use instead: ros_ur10 for example-robot-data's ur10, say."""
    if catalogue_urdf(f"ros_{source}") is not None:
        return (f"; {source} (example-robot-data) is laid out differently: use ros_{source}, UR's own "
                "description shipped with pincal")
    return "; pincal ships UR arms in that layout: " + ", ".join(f"ros_{m}" for m in UR_MODELS)


def load_ur_arm(source: str) -> Robot:
    """A UR arm in ur_description's layout, its chain ending at ``wrist_3_joint`` (whatever its tool frames).

    Raises:
        RobotError: The URDF lacks one of UR's six joints, or is not laid out as ur_description lays it out.
    """
    from pincal.robot import resolve_urdf

    urdf = resolve_urdf(source)
    missing = [name for name in JOINTS.values() if name not in read_joint_origins(urdf)]
    if missing:
        raise RobotError(f"{urdf.name}: no joint {', '.join(repr(m) for m in missing)}: not a UR arm in "
                         f"ur_description's layout (tf_prefix \"\"){_layout_hint(source)}")
    robot = load_robot(source, JOINTS["wrist_3"])  # the joint's own frame: no tool frame needed
    check_ur_layout(robot)
    return robot


def apply_ur_calibration(robot: Robot, kinematics: URKinematics) -> dict[str, pin.SE3]:
    """The URDF joint origins that give ``robot`` the calibrated geometry: joint name -> placement [m].

    For the six arm joints these are the segments themselves; a ``flange``
    segment becomes the origin of :data:`FLANGE_JOINT`.

    Raises:
        RobotError: The robot is not in ur_description's layout.
    """
    check_ur_layout(robot)
    origins = {JOINTS[s]: pin.SE3(kinematics.segments[s]) for s in SEGMENTS}
    if "flange" in kinematics.segments:
        if not robot.model.existFrame(FLANGE_JOINT):
            raise RobotError(f"{robot.urdf_path.name}: no fixed joint '{FLANGE_JOINT}' to carry the flange correction")
        origins[FLANGE_JOINT] = kinematics.segments["flange"] * _FLANGE_ORIGIN
    return origins


def ur_calibration_origins(robot: Robot, yaml_path: str | Path, convention: str = "as_written") -> URImport:
    """Read a kinematics YAML (or a controller's ``calibration.conf``), check it against the robot's UR
    model, and return the joint origins to write.

    Raises:
        RobotError: The robot is not a UR arm in ur_description's layout, or its model is unknown.
        DataError: The file is malformed, of another model, or broken.
    """
    check_ur_layout(robot)
    model = ur_model_of(robot)
    if model is None:
        raise RobotError(
            f"{robot.urdf_path.name}: cannot tell which UR model this is: its joint origins are not within "
            f"{MODEL_TOLERANCE * 1e3:g} mm of any of {', '.join(UR_MODELS)}"
        )
    if Path(yaml_path).suffix.lower() == ".conf":
        kinematics = ur_dh_kinematics(model, read_calibration_conf(yaml_path))
    else:
        kinematics = read_ur_yaml(yaml_path, convention)
    check_matches_model(kinematics, model, str(yaml_path))
    return URImport(model, kinematics.hash, apply_ur_calibration(robot, kinematics))


def ur_kinematics_of(robot: Robot, origins: Mapping[str, pin.SE3]) -> URKinematics:
    """The six segments of a ur_description-layout robot: ``origins`` where given, else its URDF's."""
    nominal = robot.urdf.joint_origins
    return URKinematics({seg: origins.get(joint, nominal[joint]) for seg, joint in JOINTS.items()})


def import_ur(
    robot_source: str, yaml_path: str | Path, out_path: str | Path, convention: str = "as_written"
) -> URImport:
    """Write ``out_path``: the robot's URDF with the six joint origins of a UR kinematics YAML.

    Args:
        robot_source: A URDF path or a robot name (``"ros_ur5e"``) in ur_description's layout.
        yaml_path: The ur_calibration kinematics file.
        out_path: The calibrated URDF; every byte but the six ``<origin>`` tags is kept.
        convention: How to read the angles (see :func:`read_ur_yaml`).

    Raises:
        OutputError: ``out_path`` is an input or cannot be written.
        RobotError, DataError: See :func:`ur_calibration_origins`; nothing is written then.
    """
    robot = load_ur_arm(robot_source)
    check_outputs([out_path], [robot.urdf_path, yaml_path])
    result = ur_calibration_origins(robot, yaml_path, convention)
    write_patched_urdf(robot.urdf, out_path, result.origins)
    return result


# --- calibration.conf --------------------------------------------------------------------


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
        if section != "mounting" or not equals or key not in _DELTAS:
            continue
        if key in deltas:
            raise DataError(f"{path}:{number}: {key} is given twice in [mounting]")
        deltas[key] = _conf_vector(value, f"{path}:{number}: {key}")
    if not seen:
        raise DataError(f"{path}: no [mounting] section (is this a UR calibration.conf?)")
    for key in _DELTAS:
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


def ur_dh_kinematics(model: str, deltas: Mapping[str, np.ndarray] | None = None) -> URKinematics:
    """The exact ur_description segments of UR's DH chain with calibration.conf deltas.

    The chain is ``T_i = Rz(theta_i + dtheta_i) Tz(d_i + dd_i) Tx(a_i + da_i)
    Rx(alpha_i + dalpha_i)`` from UR's Base frame (base_link_inertia) to the
    flange (DH frame 6 = wrist_3_link = tool0), with UR's nominal DH of ``model``.

    Joint ``i``'s URDF frame sits on joint ``i``'s axis, turned by ``dtheta_i``;
    each is then slid along its own axis, and a link frame spun about it
    (moves that commute with the joint rotation, so the chain is unchanged),
    so that every segment lands near its nominal value: the shoulder and
    wrist_3 joints keep their full ``d``, a joint after a parallel axis lies
    at its nominal height along that axis, other joints at the point of their
    axis nearest the nominal one, and the upper arm and forearm link frames
    are spun to point along their arm. Calibrations whose parallel axes put
    ``d`` hundreds of metres out thus give ordinary segments. Non-zero
    ``a_6``/``alpha_6`` give a ``flange`` segment (see :data:`FLANGE_JOINT`).

    Args:
        model: One of :data:`UR_MODELS`.
        deltas: ``delta_theta``, ``delta_a``, ``delta_d``, ``delta_alpha`` (six
            values each, as from :func:`read_calibration_conf`); a missing key is zeros.
    """
    theta, d, a, alpha = _calibrated_dh(model, deltas or {})
    segments, pending = [], pin.SE3.Identity()  # pending: DH frame i-1 in link frame i-1
    for k in range(6):
        axis = pending * _se3(rot_z(theta[k]))
        slide = d[k] if k in (0, 5) else _slide(axis, _nominal_translation(model, k))
        segments.append(axis * _se3(translation=(0.0, 0.0, slide)))
        pending = _se3(translation=(0.0, 0.0, d[k] - slide)) * _se3(translation=(a[k], 0.0, 0.0)) * _se3(rot_x(alpha[k]))
    spins = [0.0] * 6
    for k in (2, 3):  # the segments after a parallel axis: spin their parent link along the arm
        spins[k - 1] = _spin(segments[k].translation, _nominal_translation(model, k))
    result = {
        name: _se3(rot_z(-spins[k - 1] if k else 0.0)) * segments[k] * _se3(rot_z(spins[k]))
        for k, name in enumerate(SEGMENTS)
    }
    if not pending.isIdentity(1e-12):  # a6 or alpha6 beyond rounding
        result["flange"] = pending
    return URKinematics(result)


def _calibrated_dh(model: str, deltas: Mapping[str, np.ndarray]) -> tuple[np.ndarray, ...]:
    if model not in UR_DH:
        raise RobotError(f"unknown UR model '{model}' (known: {', '.join(UR_MODELS)})")
    values = {}
    for key in _DELTAS:
        values[key] = np.asarray(deltas.get(key, np.zeros(6)), dtype=float).reshape(-1)
        if values[key].size != 6 or not np.all(np.isfinite(values[key])):
            raise DataError(f"{key} must hold six finite numbers, got {values[key].tolist()}")
    d, a = (np.array(v) for v in UR_DH[model])
    return (
        values["delta_theta"],
        d + values["delta_d"],
        a + values["delta_a"],
        np.array(UR_DH_ALPHA) + values["delta_alpha"],
    )


def _nominal_translation(model: str, k: int) -> np.ndarray:
    """Segment k's nominal translation, Tx(a_{k-1}) Rx(alpha_{k-1}) Tz(d_k), in its parent link frame [m]."""
    d, a = UR_DH[model]
    alpha = UR_DH_ALPHA[k - 1]
    return np.array([a[k - 1], -math.sin(alpha) * d[k], math.cos(alpha) * d[k]])


def _slide(axis: pin.SE3, target: np.ndarray) -> float:
    """How far along its z axis to move ``axis`` (a frame on the joint axis) to approach ``target``.

    An axis roughly parallel to the parent's z keeps the target's height along
    the parent axis; any other takes the point nearest the target.
    """
    direction, origin = axis.rotation[:, 2], axis.translation
    if abs(direction[2]) >= 0.5:
        return float((target[2] - origin[2]) / direction[2])
    return float(direction @ (target - origin))


def _spin(translation: np.ndarray, target: np.ndarray) -> float:
    """The turn about z that brings ``translation``'s xy part onto ``target``'s direction [rad]."""
    if math.hypot(*translation[:2]) < 1e-9 or math.hypot(*target[:2]) < 1e-9:
        return 0.0
    angle = math.atan2(translation[1], translation[0]) - math.atan2(target[1], target[0])
    return math.remainder(angle, 2.0 * math.pi)
