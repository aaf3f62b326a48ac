"""Write robots/ros_<model>.urdf: ur_description's URDF of each Universal Robots arm.

Run by hand when the inputs change; the output is deterministic::

    .venv/bin/python tools/generate_ur_urdfs.py --kinematics-dir ../shared/data/ur_calibrations

Each file is the expansion of the ``ur_robot`` macro of Universal Robots' ROS 2
description (github.com/UniversalRobots/Universal_Robots_ROS2_Description,
``urdf/ur_macro.xacro``, BSD-3-Clause, Universal Robots A/S) with tf_prefix "":
the same links, joints and joint names, with

- the six joint origins taken from ``default_<model>.yaml`` (that repository's
  ``config/<model>/default_kinematics.yaml``) and written exactly as xacro
  writes them: each YAML number's Python ``str`` as URDF ``xyz`` / ``rpy``
  (so the angles are read as URDF fixed-axis rpy, as ur_description does);
- joint limits from ``config/<model>/joint_limits.yaml`` (below, in degrees
  as there; converted with ``math.radians`` as xacro's ``!degrees`` does);
- mesh references and mesh offsets from ``config/<model>/visual_parameters.yaml``
  (commit 9743c9665f6e62265c84d698f85f22646b44f066); the meshes are not shipped.

Left out, as pincal needs none of them: inertials, ``<ros2_control>``,
``<transmission>``, the ``ft_frame`` link of newer releases, the ``world`` link.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import yaml

MODELS = ("ur3", "ur3e", "ur5", "ur5e", "ur10", "ur10e", "ur16e")
SEGMENTS = ("shoulder", "upper_arm", "forearm", "wrist_1", "wrist_2", "wrist_3")
AXES = ("x", "y", "z")
ANGLES = ("roll", "pitch", "yaw")
# (joint, parent link, child link), in ur_macro.xacro's order; joint k carries segment k.
JOINTS = (
    ("shoulder_pan_joint", "base_link_inertia", "shoulder_link"),
    ("shoulder_lift_joint", "shoulder_link", "upper_arm_link"),
    ("elbow_joint", "upper_arm_link", "forearm_link"),
    ("wrist_1_joint", "forearm_link", "wrist_1_link"),
    ("wrist_2_joint", "wrist_1_link", "wrist_2_link"),
    ("wrist_3_joint", "wrist_2_link", "wrist_3_link"),
)
PI = str(math.pi)
HALF_PI = str(math.pi / 2.0)

# joint_limits.yaml: max_effort [N m] and max_velocity [deg/s] per joint; positions are
# +-360 deg for every joint but the elbow (+-180 deg), for all seven models.
LIMITS = {
    "ur3": ((56.0, 56.0, 28.0, 12.0, 12.0, 12.0), (180.0, 180.0, 180.0, 360.0, 360.0, 360.0)),
    "ur3e": ((56.0, 56.0, 28.0, 12.0, 12.0, 12.0), (180.0, 180.0, 180.0, 360.0, 360.0, 360.0)),
    "ur5": ((150.0, 150.0, 150.0, 28.0, 28.0, 28.0), (180.0,) * 6),
    "ur5e": ((150.0, 150.0, 150.0, 28.0, 28.0, 28.0), (180.0,) * 6),
    "ur10": ((330.0, 330.0, 150.0, 56.0, 56.0, 56.0), (120.0, 120.0, 180.0, 180.0, 180.0, 180.0)),
    "ur10e": ((330.0, 330.0, 150.0, 56.0, 56.0, 56.0), (120.0, 120.0, 180.0, 180.0, 180.0, 180.0)),
    "ur16e": ((330.0, 330.0, 150.0, 54.0, 54.0, 54.0), (120.0, 120.0, 180.0, 180.0, 180.0, 180.0)),
}
POSITION_DEG = (360.0, 360.0, 180.0, 360.0, 360.0, 360.0)

# visual_parameters.yaml mesh_offset: z of upper_arm, forearm, wrist_1, wrist_2 and (y, z) of wrist_3 [m].
MESH_OFFSETS = {
    "ur3": (0.1198, 0.0275, -0.085, -0.083, (-0.00255, -0.082)),
    "ur3e": (0.12, 0.027, -0.104, -0.08535, (0.0, -0.0921)),
    "ur5": (0.13585, 0.0165, -0.093, -0.095, (0.0, -0.0818)),
    "ur5e": (0.138, 0.007, -0.127, -0.0997, (0.0, -0.0989)),
    "ur10": (0.220941, 0.049042, -0.1149, -0.1158, (0.0, -0.0922)),
    "ur10e": (0.1762, 0.0393, -0.135, -0.12, (0.0, -0.1168)),
    "ur16e": (0.1762, 0.0393, -0.135, -0.12, (0.0, -0.1168)),
}
# (link, mesh file name); the UR16e shares every mesh but its arms with the UR10e.
MESHES = (
    ("base_link_inertia", "base"),
    ("shoulder_link", "shoulder"),
    ("upper_arm_link", "upperarm"),
    ("forearm_link", "forearm"),
    ("wrist_1_link", "wrist1"),
    ("wrist_2_link", "wrist2"),
    ("wrist_3_link", "wrist3"),
)


def mesh_folder(model: str, mesh: str) -> str:
    if model == "ur16e" and mesh not in ("upperarm", "forearm"):
        return "ur10e"
    return model


def visual_origins(model: str) -> dict[str, tuple[str, str]]:
    """(xyz, rpy) of each link's meshes, as ur_macro.xacro places them."""
    upper, fore, w1, w2, (w3y, w3z) = MESH_OFFSETS[model]
    arm_rpy = f"{HALF_PI} 0 {-math.pi / 2.0}"
    return {
        "base_link_inertia": ("0 0 0", f"0 0 {PI}"),
        "shoulder_link": ("0 0 0", f"0 0 {PI}"),
        "upper_arm_link": (f"0 0 {upper}", arm_rpy),
        "forearm_link": (f"0 0 {fore}", arm_rpy),
        "wrist_1_link": (f"0 0 {w1}", f"{HALF_PI} 0 0"),
        "wrist_2_link": (f"0 0 {w2}", "0 0 0"),
        "wrist_3_link": (f"0 {w3y or 0} {w3z}", f"{HALF_PI} 0 0"),
    }


def read_kinematics(path: Path) -> dict[str, tuple[str, str]]:
    """(xyz, rpy) text of each segment: the YAML numbers as xacro prints them."""
    kinematics = yaml.safe_load(path.read_text(encoding="utf-8"))["kinematics"]
    return {
        name: (
            " ".join(str(kinematics[name][k]) for k in AXES),
            " ".join(str(kinematics[name][k]) for k in ANGLES),
        )
        for name in SEGMENTS
    }


def header(model: str) -> str:
    return (
        f"<!-- {model.upper()}: the URDF that Universal Robots' ROS 2 description builds, expanded.\n"
        "     Source: github.com/UniversalRobots/Universal_Robots_ROS2_Description, urdf/ur_macro.xacro\n"
        f"     (macro ur_robot, tf_prefix \"\") with config/{model}/default_kinematics.yaml, joint_limits.yaml\n"
        "     and visual_parameters.yaml. Licence: BSD-3-Clause, Copyright (c) Universal Robots A/S.\n"
        f"     Generated by tools/generate_ur_urdfs.py from default_{model}.yaml: the six joint origins are\n"
        "     that file's numbers as written, read as URDF xyz/rpy as ur_description does. Meshes are\n"
        "     package:// references (not shipped); inertials, ros2_control and transmissions are left out.\n"
        "     Do not edit by hand: re-run the script. -->\n"
    )


def link(name: str, model: str, origins: dict[str, tuple[str, str]]) -> list[str]:
    mesh = dict(MESHES).get(name)
    if mesh is None:
        return [f'  <link name="{name}"/>']
    xyz, rpy = origins[name]
    folder = mesh_folder(model, mesh)
    lines = [f'  <link name="{name}">']
    for kind, ext in (("visual", "dae"), ("collision", "stl")):
        lines += [
            f"    <{kind}>",
            f'      <origin xyz="{xyz}" rpy="{rpy}"/>',
            "      <geometry>",
            f'        <mesh filename="package://ur_description/meshes/{folder}/{kind}/{mesh}.{ext}"/>',
            "      </geometry>",
            f"    </{kind}>",
        ]
    return lines + ["  </link>"]


def fixed_joint(name: str, parent: str, child: str, rpy: str) -> list[str]:
    return [
        f'  <joint name="{name}" type="fixed">',
        f'    <parent link="{parent}"/>',
        f'    <child link="{child}"/>',
        f'    <origin xyz="0 0 0" rpy="{rpy}"/>',
        "  </joint>",
    ]


def revolute_joint(k: int, model: str, origin: tuple[str, str]) -> list[str]:
    name, parent, child = JOINTS[k]
    efforts, velocities = LIMITS[model]
    limit = math.radians(POSITION_DEG[k])
    return [
        f'  <joint name="{name}" type="revolute">',
        f'    <parent link="{parent}"/>',
        f'    <child link="{child}"/>',
        f'    <origin xyz="{origin[0]}" rpy="{origin[1]}"/>',
        '    <axis xyz="0 0 1"/>',
        (f'    <limit lower="{-limit}" upper="{limit}" effort="{efforts[k]}" '
         f'velocity="{math.radians(velocities[k])}"/>'),
        '    <dynamics damping="0" friction="0"/>',
        "  </joint>",
    ]


def urdf_text(model: str, kinematics: dict[str, tuple[str, str]]) -> str:
    origins = visual_origins(model)
    lines = ['<?xml version="1.0"?>', header(model).rstrip("\n"), f'<robot name="{model}">']
    lines += ["  <!-- links: main serial chain -->"]
    for name in ("base_link", "base_link_inertia") + tuple(child for _, _, child in JOINTS):
        lines += link(name, model, origins)
    lines += ["  <!-- joints: main serial chain -->"]
    lines += fixed_joint("base_link-base_link_inertia", "base_link", "base_link_inertia", f"0 0 {PI}")
    for k, segment in enumerate(SEGMENTS):
        lines += revolute_joint(k, model, kinematics[segment])
    lines += ["  <!-- ROS-Industrial 'base' frame: base_link to UR 'Base' coordinates -->"]
    lines += ['  <link name="base"/>']
    lines += fixed_joint("base_link-base_fixed_joint", "base_link", "base", f"0 0 {PI}")
    lines += ["  <!-- ROS-Industrial 'flange' frame: attachment point for end effectors -->"]
    lines += ['  <link name="flange"/>']
    lines += fixed_joint("wrist_3-flange", "wrist_3_link", "flange", f"0 {-math.pi / 2.0} {-math.pi / 2.0}")
    lines += ["  <!-- ROS-Industrial 'tool0' frame: all-zeros tool frame -->"]
    lines += ['  <link name="tool0"/>']
    lines += fixed_joint("flange-tool0", "flange", "tool0", f"{HALF_PI} 0 {HALF_PI}")
    return "\n".join(lines + ["</robot>", ""])


def generate(kinematics_dir: Path, out_dir: Path) -> list[Path]:
    """Write ros_<model>.urdf for every model into ``out_dir``; returns the paths."""
    written = []
    for model in MODELS:
        kinematics = read_kinematics(kinematics_dir / f"default_{model}.yaml")
        path = out_dir / f"ros_{model}.urdf"
        path.write_bytes(urdf_text(model, kinematics).encode("utf-8"))
        written.append(path)
    return written


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kinematics-dir", type=Path, required=True,
                        help="folder holding default_<model>.yaml for every model")
    parser.add_argument("--out-dir", type=Path, default=Path(__file__).resolve().parents[1] / "robots",
                        help="where to write ros_<model>.urdf (default: robots/)")
    args = parser.parse_args(argv)
    for path in generate(args.kinematics_dir, args.out_dir):
        print(path)


if __name__ == "__main__":
    main()
