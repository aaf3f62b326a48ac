"""Tests for pincal.io.urdf_export: lossless URDF origin patching."""

from __future__ import annotations

import difflib
import math
import os
import re
from pathlib import Path

import example_robot_data
import numpy as np
import pinocchio as pin
import pytest
from example_robot_data.robots_loader import ROBOTS

from pincal.errors import OutputError, RobotError
from pincal.io.urdf_export import (
    patch_joint_origins,
    read_joint_origins,
    rotation_to_rpy,
    write_corrected_urdf,
)

EXTRA = '  <!-- added by the test -->\n  <vendor:thing xmlns:vendor="urn:x" a="1"/>\n'

SMALL_URDF = b"""<?xml version="1.0" ?>
<robot name="small">
  <link name="base"/>
  <link name="a"/>
  <link name="b"/>
  <link name="c"/>
  <joint name="j1" type="revolute">
    <parent link="base"/>
    <child link="a"/>
    <axis xyz="0 0 1"/>
    <limit effort="1" velocity="1" lower="-1" upper="1"/>
  </joint>
  <joint name="j2" type="revolute">
    <origin rpy="0.1 0.2 0.3" foo='bar' />
    <parent link="a"/>
    <child link="b"/>
    <axis xyz="0 0 1"/>
    <limit effort="1" velocity="1" lower="-1" upper="1"/>
  </joint>
  <joint name="j3" type="revolute">
    <origin xyz="1 2 3"/>
    <parent link="b"/>
    <child link="c"/>
    <axis xyz="0 0 1"/>
    <limit effort="1" velocity="1" lower="-1" upper="1"/>
  </joint>
  <transmission name="t">
    <joint name="j1"><origin xyz="9 9 9"/></joint>
  </transmission>
</robot>
"""


def erd_urdf(name: str) -> Path:
    cls = ROBOTS[name]
    rel = os.path.join(cls.path, cls.urdf_subpath, cls.urdf_filename)
    return Path(example_robot_data.getModelPath(rel), rel)


def assert_se3_close(a: pin.SE3, b: pin.SE3, tol: float = 1e-12) -> None:
    np.testing.assert_allclose(a.homogeneous, b.homogeneous, rtol=0, atol=tol)


def perturbed(placement: pin.SE3, rng: np.random.Generator) -> pin.SE3:
    twist = np.concatenate([rng.normal(0, 5e-3, 3), rng.normal(0, 2e-2, 3)])
    return placement * pin.exp6(pin.Motion(twist))


def owning_joint(lines: list[str], index: int) -> str | None:
    """Name of the nearest <joint name=...> opened at or above line ``index``."""
    for line in reversed(lines[: index + 1]):
        match = re.search(r'<joint\s[^>]*name="([^"]+)"', line)
        if match:
            return match.group(1)
    return None


@pytest.mark.parametrize("robot", ["ur5", "panda", "xarm7"])
def test_patch_changes_only_the_patched_origins(robot: str, tmp_path: Path) -> None:
    text = erd_urdf(robot).read_text()
    text = text.replace("</robot>", EXTRA + "</robot>")
    source = tmp_path / "in.urdf"
    source.write_text(text)
    original_bytes = source.read_bytes()

    model_in = pin.buildModelFromUrdf(str(source))
    origins_in = read_joint_origins(source)
    rng = np.random.default_rng(len(robot))
    movable = [n for n in model_in.names[1:] if n in origins_in]
    chosen = [movable[i] for i in sorted(rng.choice(len(movable), 3, replace=False))]
    new = {name: perturbed(origins_in[name], rng) for name in chosen}

    out = tmp_path / "out.urdf"
    write_corrected_urdf(source, out, new)
    assert source.read_bytes() == original_bytes

    # (a) Only <origin> lines of the patched joints differ.
    before, after = text.splitlines(), out.read_text().splitlines()
    changed_joints = set()
    for op, i1, i2, j1, j2 in difflib.SequenceMatcher(None, before, after, autojunk=False).get_opcodes():
        if op == "equal":
            continue
        assert op == "replace" and i2 - i1 == j2 - j1, (op, before[i1:i2], after[j1:j2])
        for i, j in zip(range(i1, i2), range(j1, j2)):
            assert before[i].lstrip().startswith("<origin"), before[i]
            assert after[j].lstrip().startswith("<origin"), after[j]
            changed_joints.add(owning_joint(before, i))
    assert changed_joints == set(chosen)
    assert EXTRA in out.read_text()

    # (b) Pinocchio sees exactly the substituted origins.
    model_out = pin.buildModelFromUrdf(str(out))
    assert list(model_out.names) == list(model_in.names)
    for jid in range(1, model_in.njoints):
        name = model_in.names[jid]
        if name in new:
            expected = model_in.jointPlacements[jid] * origins_in[name].inverse() * new[name]
            assert_se3_close(model_out.jointPlacements[jid], expected)
        else:
            assert np.array_equal(
                model_out.jointPlacements[jid].homogeneous,
                model_in.jointPlacements[jid].homogeneous,
            )


def test_patch_fixed_joint_moves_its_frame(tmp_path: Path) -> None:
    source = erd_urdf("panda")
    model_in = pin.buildModelFromUrdf(str(source))
    origins_in = read_joint_origins(source)
    new = {"panda_joint8": perturbed(origins_in["panda_joint8"], np.random.default_rng(8))}
    out = tmp_path / "out.urdf"
    write_corrected_urdf(source, out, new)
    model_out = pin.buildModelFromUrdf(str(out))
    fid = model_in.getFrameId("panda_joint8")
    expected = model_in.frames[fid].placement * origins_in["panda_joint8"].inverse() * new["panda_joint8"]
    assert_se3_close(model_out.frames[fid].placement, expected)


def rpy_cases() -> list[np.ndarray]:
    rng = np.random.default_rng(1)
    cases = [rng.uniform([-math.pi, -math.pi / 2, -math.pi], [math.pi, math.pi / 2, math.pi]) for _ in range(500)]
    for offset in [0.0, 1e-15, 1e-12, 1e-9, 1e-6, 1e-3]:
        for sign in (1.0, -1.0):
            for _ in range(50):
                roll, yaw = rng.uniform(-math.pi, math.pi, 2)
                cases.append(np.array([roll, sign * (math.pi / 2 - offset), yaw]))
    return cases


def test_rpy_round_trip() -> None:
    rotations = [pin.rpy.rpyToMatrix(rpy) for rpy in rpy_cases()]
    rotations += [pin.SE3.Random().rotation for _ in range(500)]
    for rotation in rotations:
        rpy = rotation_to_rpy(rotation)
        assert -math.pi / 2 <= rpy[1] <= math.pi / 2
        np.testing.assert_allclose(pin.rpy.rpyToMatrix(rpy), rotation, rtol=0, atol=1e-12)


def test_read_joint_origins_matches_pinocchio_for_chained_joints() -> None:
    source = erd_urdf("ur5")
    model = pin.buildModelFromUrdf(str(source))
    origins = read_joint_origins(source)
    # These joints' parent links are the child links of the previous movable
    # joint, so Pinocchio's joint placement is the URDF origin itself.
    for name in ["shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_3_joint"]:
        assert_se3_close(model.jointPlacements[model.getJointId(name)], origins[name], 1e-15)


def test_read_joint_origins_defaults_and_direct_children_only(tmp_path: Path) -> None:
    source = tmp_path / "small.urdf"
    source.write_bytes(SMALL_URDF)
    origins = read_joint_origins(source)
    assert set(origins) == {"j1", "j2", "j3"}
    assert_se3_close(origins["j1"], pin.SE3.Identity(), 0)
    np.testing.assert_array_equal(origins["j2"].translation, np.zeros(3))
    np.testing.assert_array_equal(origins["j3"].rotation, np.eye(3))
    np.testing.assert_array_equal(origins["j3"].translation, [1, 2, 3])


def test_patch_inserts_and_extends_origins() -> None:
    x = pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, 0.5), np.array([-0.0, 0.25, 1e-7]))
    out = patch_joint_origins(SMALL_URDF, {"j1": x, "j2": x, "j3": x}).decode()
    assert out.startswith('<?xml version="1.0" ?>\n') and out.endswith("</robot>\n")
    # j1 had no origin: a new first child, indented like its siblings.
    assert '<joint name="j1" type="revolute">\n    <origin xyz="0.0 0.25 1e-07" rpy="0.0 0.0 0.5"/>\n    <parent' in out
    # j2 keeps attribute order, quoting and spacing; the missing xyz is appended.
    assert "<origin rpy=\"0.0 0.0 0.5\" foo='bar' xyz=\"0.0 0.25 1e-07\" />" in out
    assert '<origin xyz="0.0 0.25 1e-07" rpy="0.0 0.0 0.5"/>\n    <parent link="b"/>' in out
    # The <joint> inside <transmission> is not a kinematic joint.
    assert '<joint name="j1"><origin xyz="9 9 9"/></joint>' in out


def test_full_precision_survives_pinocchio(tmp_path: Path) -> None:
    source = erd_urdf("ur5")
    rng = np.random.default_rng(3)
    new = {
        "shoulder_lift_joint": pin.SE3(pin.rpy.rpyToMatrix(0.3, math.pi / 2 - 1e-9, -2.0), rng.normal(size=3)),
        "elbow_joint": pin.SE3(pin.rpy.rpyToMatrix(-1.0, -math.pi / 2, 2.5), rng.normal(size=3) / 3),
        "wrist_1_joint": pin.SE3.Random(),
    }
    out = tmp_path / "out.urdf"
    write_corrected_urdf(source, out, new)
    model = pin.buildModelFromUrdf(str(out))
    read_back = read_joint_origins(out)
    for name, placement in new.items():
        assert_se3_close(model.jointPlacements[model.getJointId(name)], placement)
        assert_se3_close(read_back[name], placement)


def test_refuses_to_overwrite_the_source(tmp_path: Path) -> None:
    source = tmp_path / "robot.urdf"
    source.write_bytes(SMALL_URDF)
    with pytest.raises(OutputError, match="robot.urdf"):
        write_corrected_urdf(source, tmp_path / "." / "robot.urdf", {"j1": pin.SE3.Random()})
    assert source.read_bytes() == SMALL_URDF
    os.link(source, tmp_path / "hardlink.urdf")
    with pytest.raises(OutputError):
        write_corrected_urdf(source, tmp_path / "hardlink.urdf", {"j1": pin.SE3.Random()})
    assert source.read_bytes() == SMALL_URDF


def test_unknown_joint(tmp_path: Path) -> None:
    source = tmp_path / "robot.urdf"
    source.write_bytes(SMALL_URDF)
    with pytest.raises(RobotError, match="'no_such_joint'") as info:
        write_corrected_urdf(source, tmp_path / "out.urdf", {"no_such_joint": pin.SE3.Identity()})
    assert "robot.urdf" in str(info.value)
    assert not (tmp_path / "out.urdf").exists()
    assert source.read_bytes() == SMALL_URDF


def test_malformed_xml(tmp_path: Path) -> None:
    source = tmp_path / "broken.urdf"
    source.write_bytes(SMALL_URDF.replace(b"</transmission>", b""))
    with pytest.raises(RobotError, match="broken.urdf") as info:
        read_joint_origins(source)
    assert "\n" not in str(info.value)
    with pytest.raises(RobotError, match="broken.urdf"):
        write_corrected_urdf(source, tmp_path / "out.urdf", {})
    with pytest.raises(RobotError, match="missing.urdf"):
        read_joint_origins(tmp_path / "missing.urdf")


def test_duplicate_joint() -> None:
    text = SMALL_URDF.replace(b'<joint name="j3"', b'<joint name="j2"')
    with pytest.raises(RobotError, match="'j2'"):
        patch_joint_origins(text, {}, source="dup.urdf")


def test_output_into_missing_directory(tmp_path: Path) -> None:
    source = tmp_path / "robot.urdf"
    source.write_bytes(SMALL_URDF)
    with pytest.raises(OutputError, match="out.urdf"):
        write_corrected_urdf(source, tmp_path / "missing" / "out.urdf", {"j1": pin.SE3.Random()})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["robot.urdf"]
    assert source.read_bytes() == SMALL_URDF


def test_failed_replace_leaves_no_temporary(tmp_path: Path) -> None:
    source = tmp_path / "robot.urdf"
    source.write_bytes(SMALL_URDF)
    (tmp_path / "out.urdf").mkdir()
    with pytest.raises(OutputError, match="out.urdf"):
        write_corrected_urdf(source, tmp_path / "out.urdf", {"j1": pin.SE3.Random()})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.urdf", "robot.urdf"]
    assert source.read_bytes() == SMALL_URDF
