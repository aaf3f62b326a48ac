"""Robots described in xacro: expanded by the xacro package (no ROS), calibrated as their URDF is, written back.

A xacro written here, as description packages write them (a macro with a
prefix in a package of its own, ``$(find PKG)`` includes, ``package://``
mesh paths, an argument with a default), must simulate, calibrate,
compensate and validate exactly as the URDF it expands to (1e-12), and the
corrected file is that URDF with only the joint origins changed and a comment
naming the xacro and its arguments. ur_description's own UR10 xacro is run
where a copy is present ($PINCAL_UR_DESCRIPTION: the folder holding the
ur_description package); it is not shipped (tests/test_xacro.py says why).
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import numpy as np
import pytest

from pincal.cli import EXIT_OK, EXIT_USER_ERROR, main
from pincal.io.urdf_document import UrdfDocument
from pincal.io.xacro_file import expand_xacro
from pincal.model.robot import load_robot

MACRO = """<?xml version="1.0"?>
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <!-- a six-joint arm, in the way description packages write one -->
  <xacro:property name="shoulder_height" value="0.1273"/>
  <xacro:property name="upper_arm" value="0.612"/>
  <xacro:property name="forearm" value="0.5723"/>
  <xacro:macro name="probe_link" params="prefix name">
    <link name="${prefix}${name}">
      <visual><geometry><mesh filename="package://probe_description/meshes/${name}.stl"/></geometry></visual>
      <inertial><mass value="2.0"/><origin xyz="0 0 0.05"/>
        <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    </link>
  </xacro:macro>
  <xacro:macro name="probe_joint" params="prefix name parent child xyz rpy axis:='0 0 1'">
    <joint name="${prefix}${name}" type="revolute">
      <parent link="${prefix}${parent}"/><child link="${prefix}${child}"/>
      <origin xyz="${xyz}" rpy="${rpy}"/><axis xyz="${axis}"/>
      <limit lower="${-2*pi}" upper="${2*pi}" effort="100" velocity="2"/>
    </joint>
  </xacro:macro>
  <xacro:macro name="probe_arm" params="prefix">
    <link name="${prefix}base_link"/>
    <xacro:probe_link prefix="${prefix}" name="shoulder"/>
    <xacro:probe_link prefix="${prefix}" name="upper_arm"/>
    <xacro:probe_link prefix="${prefix}" name="forearm"/>
    <xacro:probe_link prefix="${prefix}" name="wrist_1"/>
    <xacro:probe_link prefix="${prefix}" name="wrist_2"/>
    <xacro:probe_link prefix="${prefix}" name="wrist_3"/>
    <link name="${prefix}tool0"/>
    <xacro:probe_joint prefix="${prefix}" name="pan" parent="base_link" child="shoulder"
                       xyz="0 0 ${shoulder_height}" rpy="0 0 0"/>
    <xacro:probe_joint prefix="${prefix}" name="lift" parent="shoulder" child="upper_arm"
                       xyz="0 0.22 0" rpy="0 ${pi/2} 0" axis="0 1 0"/>
    <xacro:probe_joint prefix="${prefix}" name="elbow" parent="upper_arm" child="forearm"
                       xyz="0 -0.17 ${upper_arm}" rpy="0 0 0" axis="0 1 0"/>
    <xacro:probe_joint prefix="${prefix}" name="wrist_1" parent="forearm" child="wrist_1"
                       xyz="0 0 ${forearm}" rpy="0 ${pi/2} 0" axis="0 1 0"/>
    <xacro:probe_joint prefix="${prefix}" name="wrist_2" parent="wrist_1" child="wrist_2"
                       xyz="0 0.1157 0" rpy="0 0 0"/>
    <xacro:probe_joint prefix="${prefix}" name="wrist_3" parent="wrist_2" child="wrist_3"
                       xyz="0 0 0.1157" rpy="0 0 0" axis="0 1 0"/>
    <joint name="${prefix}flange" type="fixed">
      <parent link="${prefix}wrist_3"/><child link="${prefix}tool0"/>
      <origin xyz="0 0.0922 0" rpy="${-pi/2} 0 0"/>
    </joint>
  </xacro:macro>
</robot>
"""

TOP = """<?xml version="1.0"?>
<robot name="probe" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="prefix" default="right_"/>
  <xacro:include filename="$(find probe_description)/urdf/probe_macro.xacro"/>
  <xacro:probe_arm prefix="$(arg prefix)"/>
</robot>
"""

JOINTS = ("pan", "lift", "elbow", "wrist_1", "wrist_2", "wrist_3")


@pytest.fixture(scope="module")
def described(tmp_path_factory) -> Path:
    """packages/probe_description (the macro, a mesh folder) and robot.urdf.xacro; expanded.urdf beside them."""
    root = tmp_path_factory.mktemp("xacro")
    package = root / "packages" / "probe_description"
    (package / "urdf").mkdir(parents=True)
    (package / "meshes").mkdir()
    (package / "urdf" / "probe_macro.xacro").write_text(MACRO)
    (root / "robot.urdf.xacro").write_text(TOP)
    expansion = expand_xacro(root / "robot.urdf.xacro", [("prefix", "left_")], [root / "packages"])
    (root / "expanded.urdf").write_bytes(expansion.urdf)
    return root


def _cli(*argv) -> int:
    return main([str(a) for a in argv])


def _xacro(described: Path) -> list[str]:
    return [str(described / "robot.urdf.xacro"), "--xacro-arg", "prefix:=left_", "--package-dir",
            str(described / "packages")]


def _rows(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path, newline="") as stream:
        rows = list(csv.reader(stream))
    return rows[0], np.array([[float(v) if v else np.nan for v in row] for row in rows[1:]])


def test_the_expansion_is_the_macro_with_its_prefix_and_mesh_paths(described):
    robot = load_robot(described / "robot.urdf.xacro", "left_tool0", xacro_args=[("prefix", "left_")],
                       package_dirs=[described / "packages"])
    assert robot.joint_names == tuple(f"left_{j}" for j in JOINTS)
    assert b"package://probe_description/meshes/shoulder.stl" in robot.urdf.data
    assert robot.xacro.includes == ((described / "packages/probe_description/urdf/probe_macro.xacro").resolve(),)
    assert robot.input_files[0] == described / "robot.urdf.xacro"
    default = load_robot(described / "robot.urdf.xacro", "right_tool0", package_dirs=[described / "packages"])
    assert default.joint_names[0] == "right_pan"  # the argument's default
    plain = load_robot(described / "expanded.urdf", "left_tool0")
    for a, b in zip(robot.nominal_placements(), plain.nominal_placements()):
        assert np.allclose(a.homogeneous, b.homogeneous, atol=1e-15)


def test_simulates_and_calibrates_as_its_expanded_urdf(described, tmp_path, capsys):
    outputs = {}
    for name, robot in (("xacro", _xacro(described)), ("urdf", [str(described / "expanded.urdf")])):
        folder = tmp_path / name
        folder.mkdir()
        assert _cli("simulate", *robot, "--tool", "left_tool0", "--n", 50, "--seed", 3, "--markers", 2,
                    "--out", folder / "data.csv", "--truth", folder / "true.urdf", "--no-collision-check") == EXIT_OK
        assert _cli("calibrate", *robot, "--tool", "left_tool0", "--data", folder / "data.csv",
                    "--out", folder / "cal.urdf", "--report", folder / "report.json", "--model", "geometric",
                    "--quiet") == EXIT_OK
        outputs[name] = folder
    capsys.readouterr()
    (header_x, data_x), (header_u, data_u) = _rows(outputs["xacro"] / "data.csv"), _rows(outputs["urdf"] / "data.csv")
    assert header_x == header_u and np.allclose(data_x, data_u, rtol=0, atol=1e-12, equal_nan=True)
    report_x, report_u = (json.loads((outputs[n] / "report.json").read_text()) for n in ("xacro", "urdf"))
    values_x = np.array([p["value"] for p in report_x["parameters"]])
    values_u = np.array([p["value"] for p in report_u["parameters"]])
    assert [p["name"] for p in report_x["parameters"]] == [p["name"] for p in report_u["parameters"]]
    assert np.max(np.abs(values_x - values_u)) < 1e-12
    assert abs(report_x["rms_after"] - report_u["rms_after"]) < 1e-12
    for name in ("true.urdf", "cal.urdf"):
        from_xacro = UrdfDocument.read(outputs["xacro"] / name)
        from_urdf = UrdfDocument.read(outputs["urdf"] / name)
        for joint, placement in from_urdf.joint_origins.items():
            assert np.max(np.abs(from_xacro.joint_origins[joint].homogeneous - placement.homogeneous)) < 1e-12
        # The expanded URDF, its origins changed, and one comment naming the xacro and its arguments:
        text = (outputs["xacro"] / name).read_text()
        assert f"<!-- expanded by xacro from {described / 'robot.urdf.xacro'} with prefix:=left_ -->" in text
        assert text.replace(text[text.index("<!-- expanded"):text.index("-->") + 3], "").count("<!--") == 0
        assert "package://probe_description/meshes/wrist_3.stl" in text
    model = report_x["model"]
    assert model["xacro"] == {"arguments": {"prefix": "left_"}, "package_dirs": [str(described / "packages")]}
    assert model["urdf"] == str(described / "robot.urdf.xacro")


def test_a_xacro_calibration_is_used_on_the_robot(described, tmp_path, capsys):
    """compensate, dh and validate expand the xacro again as the report says; a changed include is refused."""
    robot = _xacro(described)
    assert _cli("simulate", *robot, "--tool", "left_tool0", "--n", 40, "--seed", 5, "--out", tmp_path / "d.csv",
                "--no-collision-check") == EXIT_OK
    assert _cli("calibrate", *robot, "--tool", "left_tool0", "--data", tmp_path / "d.csv", "--out",
                tmp_path / "cal.urdf", "--report", tmp_path / "r.json", "--model", "geometric", "--quiet") == EXIT_OK
    assert _cli("simulate", *robot, "--tool", "left_tool0", "--n", 20, "--seed", 6, "--out", tmp_path / "v.csv",
                "--no-collision-check") == EXIT_OK
    assert _cli("validate", tmp_path / "r.json", "--data", tmp_path / "v.csv", "--report", tmp_path / "a.json") == EXIT_OK
    assert _cli("dh", tmp_path / "r.json", "--out", tmp_path / "dh.yaml") == EXIT_OK
    capsys.readouterr()
    macro = described / "packages/probe_description/urdf/probe_macro.xacro"
    original = macro.read_text()
    try:
        macro.write_text(original.replace('value="0.612"', 'value="0.613"'))
        assert _cli("dh", tmp_path / "r.json", "--out", tmp_path / "dh2.yaml") == EXIT_USER_ERROR
        assert "is not the file the calibration started from" in capsys.readouterr().err
    finally:
        macro.write_text(original)
    assert not (tmp_path / "dh2.yaml").exists()


@pytest.mark.parametrize("argv, message", [
    (["--xacro-arg", "prefix=left_"], "--xacro-arg 'prefix=left_': expected NAME:=VALUE"),
    (["--xacro-arg", "prefix:=left_"], "$(find probe_description): no ROS package 'probe_description' in no folder"),
])
def test_bad_xacro_arguments_are_one_error_line(described, tmp_path, capsys, argv, message):
    code = _cli("identify", described / "robot.urdf.xacro", "--tool", "left_tool0", *argv)
    err = capsys.readouterr().err
    assert code == EXIT_USER_ERROR and err.startswith("error: ") and err.count("\n") == 1, err
    assert message in err, err


def test_xacro_errors_name_the_file_and_what_to_give(described, tmp_path, capsys):
    strict = tmp_path / "strict.urdf.xacro"
    strict.write_text(TOP.replace('<xacro:arg name="prefix" default="right_"/>', ""))
    code = _cli("identify", strict, "--tool", "left_tool0", "--package-dir", described / "packages")
    err = capsys.readouterr().err
    assert code == EXIT_USER_ERROR and "Undefined substitution argument prefix" in err and "--xacro-arg" in err, err
    assert err.startswith(f"error: {strict}: xacro cannot expand it")
    code = _cli("identify", described / "expanded.urdf", "--tool", "left_tool0", "--xacro-arg", "a:=b")
    assert code == EXIT_USER_ERROR and "is not a xacro file" in capsys.readouterr().err
    broken = tmp_path / "broken.xacro"
    broken.write_text("<robot><link name='a'>")
    assert _cli("identify", broken, "--tool", "a") == EXIT_USER_ERROR
    assert "broken.xacro: xacro cannot expand it" in capsys.readouterr().err


def test_xacro_state_is_restored(described):
    """xacro's globals ($(find), the include list, the file stack) are as before after each expansion."""
    import xacro
    import xacro.substitution_args as substitution

    before = (substitution._eval_find, xacro.all_includes, xacro.filestack)
    expand_xacro(described / "robot.urdf.xacro", [("prefix", "a_")], [described / "packages"])
    with pytest.raises(Exception):
        expand_xacro(described / "robot.urdf.xacro", [("prefix", "a_")], [])
    assert (substitution._eval_find, xacro.all_includes, xacro.filestack) == before


UR_DESCRIPTION = os.environ.get("PINCAL_UR_DESCRIPTION")


@pytest.mark.skipif(not UR_DESCRIPTION, reason="no copy of ur_description here ($PINCAL_UR_DESCRIPTION): "
                    "it is not shipped, since the tests need only what the repository's licence covers")
def test_ur10_from_ur_descriptions_own_xacro(tmp_path, capsys):
    """ur_description's ur.urdf.xacro (ur_type:=ur10) simulates and calibrates as its expansion, to 1e-12,
    and --ur-yaml writes the kinematics YAML that the xacro reads."""
    package = Path(UR_DESCRIPTION)
    top = next(p for p in (package / "urdf/ur.urdf.xacro", package / "ur_description/urdf/ur.urdf.xacro") if p.is_file())
    robot = [top, "--xacro-arg", "ur_type:=ur10", "--xacro-arg", "name:=ur", "--package-dir", package]
    expansion = expand_xacro(top, [("ur_type", "ur10"), ("name", "ur")], [package])
    (tmp_path / "ur10.urdf").write_bytes(expansion.urdf)
    reports = {}
    for name, given in (("xacro", robot), ("urdf", [tmp_path / "ur10.urdf"])):
        assert _cli("simulate", *given, "--tool", "tool0", "--n", 60, "--seed", 2, "--out", tmp_path / f"{name}.csv",
                    "--no-collision-check") == EXIT_OK
        assert _cli("calibrate", *given, "--tool", "tool0", "--data", tmp_path / f"{name}.csv", "--model", "geometric",
                    "--out", tmp_path / f"{name}_cal.urdf", "--report", tmp_path / f"{name}.json",
                    "--ur-yaml", tmp_path / f"{name}_kinematics.yaml", "--quiet") == EXIT_OK
        reports[name] = json.loads((tmp_path / f"{name}.json").read_text())
    capsys.readouterr()
    assert np.allclose(_rows(tmp_path / "xacro.csv")[1], _rows(tmp_path / "urdf.csv")[1], rtol=0, atol=1e-12)
    values = [np.array([p["value"] for p in reports[n]["parameters"]]) for n in ("xacro", "urdf")]
    assert np.max(np.abs(values[0] - values[1])) < 1e-12
    assert (tmp_path / "xacro_kinematics.yaml").read_text() == (tmp_path / "urdf_kinematics.yaml").read_text()
    assert any(p.name == "default_kinematics.yaml" for p in expansion.yaml_files)
