"""Universal Robots factory calibrations applied to ur_description URDFs, and the UR model a calibration is of.

The arm, its segments and angle conventions: :mod:`pincal.ur.model`; the
files: :mod:`pincal.ur.files` (kinematics YAML, calibration.conf); UR's DH
chain with calibration.conf deltas: :mod:`pincal.ur.dh`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import cache
from pathlib import Path

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.model.catalogue import catalogue_urdf
from pincal.model.catalogue import ur_model as catalogue_ur_model
from pincal.errors import DataError, RobotError
from pincal.io.files import check_outputs
from pincal.io.urdf_export import read_joint_origins, write_patched_urdf
from pincal.model.robot import Robot, load_robot
from pincal.transforms import rot_z, se3
from pincal.ur.dh import ur_dh_kinematics
from pincal.ur.files import read_calibration_conf, read_ur_yaml
from pincal.ur.model import FLANGE_JOINT, JOINTS, SEGMENTS, UR_MODELS, URKinematics

__all__ = [
    "URImport",
    "apply_ur_calibration",
    "check_matches_model",
    "check_ur_layout",
    "closest_ur_model",
    "flange_pose",
    "import_ur",
    "load_ur_arm",
    "model_kinematics",
    "ur_calibration_origins",
    "ur_kinematics_of",
    "ur_model_of",
]

_FLANGE_ORIGIN = pin.SE3(pin.rpy.rpyToMatrix(0.0, -math.pi / 2.0, -math.pi / 2.0), np.zeros(3))
MODEL_TOLERANCE = 0.005  # [m] largest segment translation difference from the model's defaults
FLANGE_TOLERANCE = 0.020  # [m] largest flange position difference from the model's nominal flange
FLANGE_ANGLE_TOLERANCE = 0.1  # [rad] largest flange rotation difference from the nominal flange


@dataclass(frozen=True)
class URImport:
    """What :func:`import_ur` wrote: the model checked, the file's hash and the joint origins."""

    model: str
    hash: str | None
    origins: dict[str, pin.SE3]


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
    return URKinematics({s: se3(r, t) for s, (r, t) in zip(SEGMENTS, _default_origins(model))})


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
        pose = pose * kinematics.segments[name] * se3(rot_z(q))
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


def load_ur_arm(source: str, xacro_args=(), package_dirs=()) -> Robot:
    """A UR arm in ur_description's layout, its chain ending at ``wrist_3_joint`` (whatever its tool frames).

    ``source`` may be a xacro file (ur_description's own), expanded with
    ``xacro_args`` and ``package_dirs`` as :func:`pincal.model.robot.load_robot` does.

    Raises:
        RobotError: The URDF lacks one of UR's six joints, or is not laid out as ur_description lays it out.
    """
    from pincal.model.robot import read_description, resolve_urdf

    urdf = resolve_urdf(source)
    document, _ = read_description(urdf, xacro_args, package_dirs)
    missing = [name for name in JOINTS.values() if name not in document.joint_origins]
    if missing:
        raise RobotError(f"{urdf.name}: no joint {', '.join(repr(m) for m in missing)}: not a UR arm in "
                         f"ur_description's layout (tf_prefix \"\"){_layout_hint(source)}")
    # the joint's own frame: no tool frame needed
    robot = load_robot(source, JOINTS["wrist_3"], xacro_args=xacro_args, package_dirs=package_dirs)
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


