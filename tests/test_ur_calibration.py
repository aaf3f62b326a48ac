"""Universal Robots support: the ros_<model> URDFs, ur_calibration YAML import, calibration.conf.

The real calibrations are read from the shared data folder (they state no
licence and are not part of the project); tests that need them are skipped
when it is absent.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from conftest import SHARED_DATA
from pincal.model.catalogue import catalogue_urdf
from pincal.errors import DataError, OutputError, RobotError
from pincal.io.urdf_export import read_joint_origins, write_corrected_urdf
from pincal.model.robot import load_robot
from pincal.ur.calibration import (
    apply_ur_calibration,
    check_matches_model,
    check_ur_layout,
    closest_ur_model,
    flange_pose,
    import_ur,
    model_kinematics,
    ur_model_of,
)
from pincal.ur.dh import ur_dh_kinematics
from pincal.ur.files import read_calibration_conf, read_ur_yaml, write_ur_yaml
from pincal.ur.model import JOINTS, SEGMENTS, UR_DH, UR_DH_ALPHA, UR_MODELS, URKinematics

REPO = Path(__file__).resolve().parents[1]
#: The real calibrations state no licence: not shipped, used where present ($PINCAL_UR_CALIBRATIONS, else the shared data).
UR_DATA = Path(os.environ.get("PINCAL_UR_CALIBRATIONS", SHARED_DATA / "ur_calibrations"))
#: Real calibrations and the model their values say they are (cambel: UR3e, scorpion: UR10e).
REAL = {
    "cambel_ur3": "ur3e",
    "agimus_ur3": "ur3",
    "tungkw_ur5": "ur5",
    "haptic_ur5e": "ur5e",
    "scorpion_ur10e": "ur10e",
    "yongyu_ur10e": "ur10e",
}


@pytest.fixture(scope="module")
def ur_data() -> Path:
    if not (UR_DATA / "default_ur5.yaml").is_file():
        pytest.skip(f"shared UR calibrations not found in {UR_DATA}")
    return UR_DATA


# --- independent kinematics: plain numpy, no pincal code ---------------------------------


def rx(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def ry(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def rz(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def trans(x, y, z):
    m = np.eye(4)
    m[:3, 3] = x, y, z
    return m


def urdf_rpy(r, p, y):
    return rz(y) @ ry(p) @ rx(r)


#: base_link -> base_link_inertia (= UR's Base, DH frame 0) and wrist_3_link -> tool0, per ur_macro.xacro.
BASE = urdf_rpy(0, 0, math.pi)
TOOL = urdf_rpy(0, -math.pi / 2, -math.pi / 2) @ urdf_rpy(math.pi / 2, 0, math.pi / 2)


def yaml_chain(path: Path, q: np.ndarray, as_written: bool = True) -> np.ndarray:
    """base_link -> tool0 straight from a kinematics YAML: segment_1 Rz(q1) ... segment_6 Rz(q6) tool."""
    kinematics = yaml.safe_load(path.read_text())["kinematics"]
    pose = BASE.copy()
    for name, angle in zip(SEGMENTS, q):
        v = {k: float(kinematics[name][k]) for k in ("x", "y", "z", "roll", "pitch", "yaw")}
        if as_written:  # Eigen eulerAngles(0, 1, 2)
            rotation = rx(v["roll"]) @ ry(v["pitch"]) @ rz(v["yaw"])
        else:
            rotation = urdf_rpy(v["roll"], v["pitch"], v["yaw"])
        pose = pose @ trans(v["x"], v["y"], v["z"]) @ rotation @ rz(angle)
    return pose @ TOOL


def dh_chain(model: str, q: np.ndarray, deltas: dict | None = None) -> np.ndarray:
    """UR's DH forward kinematics, Base -> flange: prod Rz(theta + dtheta) Tz(d + dd) Tx(a + da) Rx(alpha + dalpha)."""
    zero = np.zeros(6)
    deltas = deltas or {}
    dt, da, dd, dal = (np.asarray(deltas.get(k, zero)) for k in ("delta_theta", "delta_a", "delta_d", "delta_alpha"))
    d, a = UR_DH[model]
    pose = np.eye(4)
    for i in range(6):
        pose = pose @ rz(q[i] + dt[i]) @ trans(0, 0, d[i] + dd[i]) @ trans(a[i] + da[i], 0, 0) @ rx(UR_DH_ALPHA[i] + dal[i])
    return pose


def pinocchio_tool0(robot, joint_positions: np.ndarray) -> list[np.ndarray]:
    data = robot.chain_model.createData()
    poses = []
    for q in robot.configuration(joint_positions):
        pin.framesForwardKinematics(robot.chain_model, data, q)
        poses.append(data.oMf[robot.tool_frame_id].homogeneous.copy())
    return poses


def max_errors(a: list[np.ndarray], b: list[np.ndarray]) -> tuple[float, float]:
    """Largest position [m] and rotation-matrix entry differences of two pose lists."""
    position = max(float(np.linalg.norm(x[:3, 3] - y[:3, 3])) for x, y in zip(a, b))
    rotation = max(float(np.max(np.abs(x[:3, :3] - y[:3, :3]))) for x, y in zip(a, b))
    return position, rotation


def random_q(n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, (n, 6))


# --- the generated URDFs -----------------------------------------------------------------


def test_generated_urdfs_are_up_to_date(ur_data, tmp_path):
    script = REPO / "tools" / "generate_ur_urdfs.py"
    subprocess.run(
        [sys.executable, str(script), "--kinematics-dir", str(ur_data), "--out-dir", str(tmp_path)],
        check=True, capture_output=True,
    )
    for model in UR_MODELS:
        name = f"ros_{model}.urdf"
        assert (tmp_path / name).read_bytes() == (REPO / "robots" / name).read_bytes(), f"re-run {script.name}"


@pytest.mark.parametrize("model", UR_MODELS)
def test_ros_urdf_is_ur_dh(model):
    """tool0 of ros_<model> is UR's DH flange seen from base_link: Rz(pi) * DH(q), to 1e-9 m."""
    robot = load_robot(f"ros_{model}")
    assert robot.urdf_path == catalogue_urdf(f"ros_{model}")
    assert robot.tool_frame == "tool0" and ur_model_of(robot) == model
    check_ur_layout(robot)
    # base_link_inertia and base are UR's Base frame: Rz(pi) about base_link's z, no offset.
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, pin.neutral(robot.model))
    for frame in ("base", "base_link_inertia"):
        assert np.allclose(data.oMf[robot.model.getFrameId(frame)].homogeneous, BASE, atol=1e-15)
    joints = robot.random_joint_positions(100, np.random.default_rng(1))
    ours = pinocchio_tool0(robot, joints)
    position, rotation = max_errors(ours, [BASE @ dh_chain(model, q) for q in joints])
    assert position < 1e-9 and rotation < 1e-9
    # +-2 pi for every joint but the elbow (+-pi), as UR's ROS 2 description.
    spans = [(j.lower, j.upper) for j in robot.chain]
    assert spans == [(-2 * math.pi, 2 * math.pi)] * 2 + [(-math.pi, math.pi)] + [(-2 * math.pi, 2 * math.pi)] * 3


def test_dh_of_zero_deltas_is_the_default_kinematics():
    for model in UR_MODELS:
        nominal, dh = model_kinematics(model), ur_dh_kinematics(model)
        assert set(dh.segments) == set(SEGMENTS)
        for name in SEGMENTS:
            assert np.allclose(dh.segments[name].homogeneous, nominal.segments[name].homogeneous, atol=1e-9)


# --- real factory calibrations -----------------------------------------------------------


@pytest.mark.parametrize("name", sorted(REAL))
def test_import_matches_the_yaml_as_written(ur_data, tmp_path, name):
    path = ur_data / f"{name}.yaml"
    kinematics = read_ur_yaml(path)
    model, gap = closest_ur_model(kinematics)
    assert model == REAL[name] and gap < 0.002
    out = tmp_path / f"{name}.urdf"
    result = import_ur(f"ros_{model}", path, out)
    assert result.model == model and result.hash == kinematics.hash
    robot = load_robot(str(out), "tool0")
    joints = robot.random_joint_positions(200, np.random.default_rng(2))
    ours = pinocchio_tool0(robot, joints)
    position, rotation = max_errors(ours, [yaml_chain(path, q) for q in joints])
    urdf_read = max_errors([yaml_chain(path, q) for q in joints], [yaml_chain(path, q, False) for q in joints])
    nominal = max_errors(ours, pinocchio_tool0(load_robot(f"ros_{model}"), joints))
    print(f"{name} ({model}): import vs YAML as written {position * 1e9:.3g} nm; as written vs read as URDF rpy "
          f"{urdf_read[0] * 1e6:.1f} um at tool0; calibrated vs nominal {nominal[0] * 1e3:.2f} mm")
    assert position < 1e-6 and rotation < 1e-9
    assert 1e-7 < urdf_read[0] < 1e-4  # micrometres to tens of micrometres


def _unchanged(paths: list[Path]):
    before = {p: p.read_bytes() for p in paths}
    return lambda: all(p.read_bytes() == data for p, data in before.items())


def test_broken_calibration_is_refused(ur_data, tmp_path):
    path = ur_data / "pearl_ur5e.yaml"
    unchanged = _unchanged([path, catalogue_urdf("ros_ur5e")])
    out = tmp_path / "pearl.urdf"
    with pytest.raises(DataError, match=r"pearl_ur5e\.yaml: broken ur5e calibration: its flange lands 785 mm"):
        import_ur("ros_ur5e", path, out)
    assert not out.exists() and list(tmp_path.iterdir()) == [] and unchanged()


def test_calibration_of_another_model_is_refused(ur_data, tmp_path):
    path = ur_data / "yongyu_ur10e.yaml"
    unchanged = _unchanged([path, catalogue_urdf("ros_ur5")])
    out = tmp_path / "wrong.urdf"
    with pytest.raises(DataError, match=r"yongyu_ur10e\.yaml: not a ur5 calibration: link lengths 0\.61252/0\.57131 m"
                                        r" do not match ur5 \(0\.425/0\.39225 m\).*looks like a ur10e"):
        import_ur("ros_ur5", path, out)
    assert not out.exists() and list(tmp_path.iterdir()) == [] and unchanged()


def test_import_refuses_to_overwrite_an_input(ur_data, tmp_path):
    urdf = tmp_path / "ur5e.urdf"
    urdf.write_bytes(catalogue_urdf("ros_ur5e").read_bytes())
    calibration = tmp_path / "haptic.yaml"
    calibration.write_bytes((ur_data / "haptic_ur5e.yaml").read_bytes())
    for out in (urdf, calibration):
        with pytest.raises(OutputError, match="refusing to overwrite"):
            import_ur(str(urdf), calibration, out)
    assert urdf.read_bytes() == catalogue_urdf("ros_ur5e").read_bytes()


def test_model_is_inferred_from_an_unnamed_urdf(ur_data, tmp_path):
    for model in ("ur3", "ur3e", "ur10e", "ur16e"):
        copy = tmp_path / f"my_{model}.urdf"
        copy.write_bytes(catalogue_urdf(f"ros_{model}").read_bytes())
        assert ur_model_of(load_robot(str(copy), "tool0")) == model
    out = tmp_path / "scorpion.urdf"
    assert import_ur(str(tmp_path / "my_ur10e.urdf"), ur_data / "scorpion_ur10e.yaml", out).model == "ur10e"
    # Already calibrated URDFs are still recognised (segments within 5 mm).
    assert ur_model_of(load_robot(str(out), "tool0")) == "ur10e"


def test_non_ur_robot_is_refused(ur_data, tmp_path):
    robot = load_robot("fanuc_r2000ic_165f")
    assert ur_model_of(robot) is None
    with pytest.raises(RobotError, match="no joint 'shoulder_pan_joint'"):
        check_ur_layout(robot)
    with pytest.raises(RobotError, match="no joint 'shoulder_pan_joint'"):
        import_ur("fanuc_r2000ic_165f", ur_data / "haptic_ur5e.yaml", tmp_path / "x.urdf")
    assert not (tmp_path / "x.urdf").exists()


# --- reading and writing kinematics YAML -------------------------------------------------


def test_write_then_read_as_urdf_round_trips(ur_data, tmp_path):
    original = read_ur_yaml(ur_data / "yongyu_ur10e.yaml")
    twisted = dict(original.segments)
    twisted["forearm"] = pin.SE3(urdf_rpy(0.3, 0.2, 0.0)[:3, :3], np.array([-0.6, 1e-5, 2e-16]))
    kinematics = URKinematics(twisted)
    out = tmp_path / "written.yaml"
    write_ur_yaml(kinematics, out)
    again = read_ur_yaml(out, convention="urdf")
    for name in SEGMENTS:
        assert np.allclose(again.segments[name].homogeneous, twisted[name].homogeneous, rtol=0, atol=1e-12)
    assert again.hash.startswith("calib_") and again.hash[6:].isdigit()
    text = out.read_text()
    assert "1.0e-05" in text and "2.0e-16" in text  # floats that YAML 1.1 readers (xacro) read as floats
    assert list(yaml.safe_load(text)["kinematics"]) == [*SEGMENTS, "hash"]
    # ur_description reads the file as URDF rpy: the chain of what it builds is the intended one.
    q = random_q(20, 3)
    want = [BASE @ flange_pose(kinematics, x).homogeneous @ TOOL for x in q]
    assert max_errors([yaml_chain(out, x, as_written=False) for x in q], want)[0] < 1e-12
    # Read as written instead, the twisted forearm (two non-zero angles) is not what was meant.
    wrong = read_ur_yaml(out, convention="as_written").segments["forearm"]
    assert np.max(np.abs(wrong.rotation - twisted["forearm"].rotation)) > 1e-3
    # Deterministic: the same kinematics gives the same bytes.
    write_ur_yaml(kinematics, tmp_path / "again.yaml")
    assert (tmp_path / "again.yaml").read_bytes() == out.read_bytes()


def test_numeric_strings_are_numbers(tmp_path):
    path = tmp_path / "k.yaml"
    rows = "\n".join(f"  {s}: {{x: 1e-05, y: 0, z: -0, roll: 0, pitch: 0, yaw: 0}}" for s in SEGMENTS)
    path.write_text("kinematics:\n" + rows + "\n")
    kinematics = read_ur_yaml(path)
    assert kinematics.hash is None and kinematics.segments["wrist_3"].translation[0] == 1e-05


GOOD_SEGMENT = "{x: 0, y: 0, z: 0, roll: 0, pitch: 0, yaw: 0}"


@pytest.mark.parametrize(
    "text, message",
    [
        (None, r"missing\.yaml: cannot read the kinematics file"),
        ("kinematics: {shoulder: [\n", r"bad\.yaml: not valid YAML \(line \d+\)"),
        ("- 1\n- 2\n", r"bad\.yaml: no 'kinematics' mapping at the top level"),
        ("kinematics:\n  shoulder: " + GOOD_SEGMENT + "\n", r"bad\.yaml: kinematics has no segment 'upper_arm'"),
        ("kinematics:\n" + "".join(f"  {s}: {{x: 0, y: 0, z: 0, roll: 0, pitch: 0}}\n" for s in SEGMENTS),
         r"bad\.yaml: kinematics\.shoulder has no 'yaw'"),
        ("kinematics:\n" + "".join(f"  {s}: {{x: 0, y: abc, z: 0, roll: 0, pitch: 0, yaw: 0}}\n" for s in SEGMENTS),
         r"bad\.yaml: kinematics\.shoulder\.y = 'abc' is not a finite number"),
        ("kinematics:\n" + "".join(f"  {s}: {{x: .nan, y: 0, z: 0, roll: 0, pitch: 0, yaw: yes}}\n" for s in SEGMENTS),
         r"kinematics\.shoulder\.x = nan is not a finite number"),
    ],
)
def test_bad_kinematics_files(tmp_path, text, message):
    path = tmp_path / ("missing.yaml" if text is None else "bad.yaml")
    if text is not None:
        path.write_text(text)
    with pytest.raises(DataError, match=message):
        read_ur_yaml(path)


# --- calibration.conf --------------------------------------------------------------------


def write_conf(path: Path, deltas: dict[str, np.ndarray], extra: str = "") -> Path:
    """A calibration.conf as the controller writes it (plus ``extra`` lines in [mounting])."""
    lines = ["[mounting]"]
    lines += [f"{key} = [ {', '.join(repr(float(v)) for v in deltas[key])}]"
              for key in ("delta_theta", "delta_a", "delta_d", "delta_alpha")]
    lines += ["joint_checksum = [ 0x6e0f7bf, 0xa32a713f, 0xf636a50, 0x9ec2338a, 0xa1afded8, 0xb29b2979]",
              "calibration_status = 2 # 0 == notInitialized / 1 == notLinearised / 2 == Linearised", extra]
    path.write_text("\n".join(lines) + "\n")
    return path


def assert_urdf_reproduces_dh(model: str, kinematics: URKinematics, deltas: dict, tmp_path: Path) -> None:
    """The URDF built from ``kinematics`` has tool0 = Rz(pi) * DH(q, deltas) to 1e-9 m."""
    nominal = load_robot(f"ros_{model}")
    out = tmp_path / f"{model}_dh.urdf"
    write_corrected_urdf(nominal.urdf_path, out, apply_ur_calibration(nominal, kinematics))
    robot = load_robot(str(out), "tool0")
    joints = robot.random_joint_positions(100, np.random.default_rng(5))
    position, rotation = max_errors(pinocchio_tool0(robot, joints), [BASE @ dh_chain(model, q, deltas) for q in joints])
    assert position < 1e-9 and rotation < 1e-9


@pytest.mark.parametrize("model", ["ur5e", "ur10"])
def test_calibration_conf_with_arbitrary_deltas_is_exact(tmp_path, model):
    """Any deltas, a6/alpha6 and delta_d of +-300 m on the parallel joints included."""
    rng = np.random.default_rng(7)
    deltas = {
        "delta_theta": rng.uniform(-0.7, 0.7, 6),
        "delta_a": rng.uniform(-0.01, 0.01, 6),
        "delta_d": np.concatenate([rng.uniform(-0.01, 0.01, 1), [300.0, -312.5, 12.5], rng.uniform(-0.01, 0.01, 2)]),
        "delta_alpha": rng.uniform(-0.005, 0.005, 6),
    }
    read = read_calibration_conf(write_conf(tmp_path / "calibration.conf", deltas))
    assert all(np.array_equal(read[k], deltas[k]) for k in deltas)
    kinematics = ur_dh_kinematics(model, read)
    assert "flange" in kinematics.segments  # a6, alpha6 are not zero here
    assert_urdf_reproduces_dh(model, kinematics, deltas, tmp_path)
    with pytest.raises(DataError, match="flange correction"):
        write_ur_yaml(kinematics, tmp_path / "k.yaml")


def foot_on_second_axis(p0, z0, p1, z1, x):
    """The point of line (p1, z1) in the plane through line (p0, z0) spanned by z0 and x."""
    normal = np.cross(z0, x)
    return p1 + (normal @ (p0 - p1)) / (normal @ z1) * z1


def dh_of_arm(model: str, segments: list[np.ndarray]) -> dict[str, np.ndarray]:
    """The calibration.conf deltas of a physical arm (six 4x4 segments; axis 1 = Base z, flange on axis 6).

    Frame k's z is joint k+1's axis, its origin the foot on that axis of the
    common normal with joint k's axis, its x along that normal (sense: near
    the nominal DH frame's x); frame 6 is the flange. Computed so that
    near-parallel axes (feet a kilometre out) keep full precision.
    """
    links, pose = [], np.eye(4)
    for segment in segments:
        pose = pose @ segment
        links.append(pose)
    d_nom, a_nom = UR_DH[model]
    nominal_frames, frame = [], np.eye(4)
    for i in range(6):
        frame = frame @ trans(0, 0, d_nom[i]) @ trans(a_nom[i], 0, 0) @ rx(UR_DH_ALPHA[i])
        nominal_frames.append(frame)
    frames = [np.eye(4)]
    for k in range(5):
        (p0, z0), (p1, z1) = (frames[-1][:3, 3], frames[-1][:3, 2]), (links[k + 1][:3, 3], links[k + 1][:3, 2])
        # The common normal: along z0 x z1 (near-parallel axes: far out along them, hence huge d).
        x = np.cross(z0, z1) / np.linalg.norm(np.cross(z0, z1))
        x = x if x @ nominal_frames[k][:3, 0] >= 0 else -x
        f1 = foot_on_second_axis(p0, z0, p1, z1, x)
        frame = np.eye(4)
        frame[:3, :3] = np.column_stack([x, np.cross(z1, x), z1])
        frame[:3, 3] = f1
        frames.append(frame)
    frames.append(links[5])
    theta, d, a, alpha = (np.zeros(6) for _ in range(4))
    for k in range(6):
        m = np.linalg.inv(frames[k]) @ frames[k + 1]
        theta[k] = math.atan2(m[1, 0], m[0, 0])
        d[k], a[k] = m[2, 3], m[:3, 3] @ m[:3, 0]
        y = np.array([-math.sin(theta[k]), math.cos(theta[k]), 0.0])
        alpha[k] = math.atan2(-(m[:3, 2] @ y), m[2, 2])
    return {"delta_theta": theta, "delta_a": a - a_nom, "delta_d": d - d_nom,
            "delta_alpha": np.array([math.remainder(v, 2 * math.pi) for v in alpha - UR_DH_ALPHA])}


def test_calibration_conf_of_a_tilted_arm_gives_sane_segments(tmp_path):
    """Slightly tilted parallel axes put DH d hundreds of metres out; the segments stay near nominal."""
    model, rng = "ur10e", np.random.default_rng(11)
    nominal = model_kinematics(model).segments
    physical = [trans(0, 0, nominal["shoulder"].translation[2] + 3e-4) @ rz(2e-4)]
    for name in SEGMENTS[1:]:
        twist = pin.exp6(pin.Motion(np.concatenate([rng.uniform(-5e-4, 5e-4, 3), rng.uniform(-1e-3, 1e-3, 3)])))
        physical.append(nominal[name].homogeneous @ twist.homogeneous)
    deltas = dh_of_arm(model, physical)
    # The helper is right: the DH chain with these deltas is the physical arm.
    for q in random_q(20, 12):
        truth = np.eye(4)
        for segment, angle in zip(physical, q):
            truth = truth @ segment @ rz(angle)
        assert np.allclose(dh_chain(model, q, deltas), truth, rtol=0, atol=1e-9)
    assert np.max(np.abs(deltas["delta_d"][1:4])) > 50.0  # the parallel axes' d run far out
    kinematics = ur_dh_kinematics(model, read_calibration_conf(write_conf(tmp_path / "calibration.conf", deltas)))
    assert "flange" not in kinematics.segments
    check_matches_model(kinematics, model, "calibration.conf")
    for name, segment in zip(SEGMENTS, physical):
        assert np.linalg.norm(kinematics.segments[name].translation - segment[:3, 3]) < 2e-3
        assert np.linalg.norm(pin.log3(kinematics.segments[name].rotation.T @ segment[:3, :3])) < 5e-3
    assert_urdf_reproduces_dh(model, kinematics, deltas, tmp_path)
    # And it can go to ur_description as a kinematics YAML.
    yaml_path = tmp_path / "from_conf.yaml"
    write_ur_yaml(kinematics, yaml_path)
    q = random_q(20, 13)
    assert max_errors([yaml_chain(yaml_path, x, as_written=False) for x in q],
                      [BASE @ dh_chain(model, x, deltas) @ TOOL for x in q])[0] < 1e-9


def test_calibration_conf_tolerates_other_content(tmp_path):
    path = tmp_path / "calibration.conf"
    path.write_text(
        "; UR controller\n[other]\ndelta_d = [1, 2]\n\n  [ mounting ]  \n"
        "delta_theta=[0,0,0,0,0,1e-3]   # comment\n"
        "  delta_a = [ 0, 0, 0, 0, 0, 0 ]\n"
        "delta_d = [ 0 0 0 0 0 0 ]\n"
        "delta_alpha = [ 0, 0, 0, 0, 0, 0]\n"
        "joint_raw_offset = [ 0x31aa98, 0x324a55, 0xd4b163, 0xdd705d, 0xdce343, 0xdce0d7]\n"
        "[later]\ndelta_a = nonsense\n"
    )
    deltas = read_calibration_conf(path)
    assert deltas["delta_theta"][5] == 1e-3 and not deltas["delta_d"].any()


ZEROS = "[0, 0, 0, 0, 0, 0]"


@pytest.mark.parametrize(
    "body, message",
    [
        ("[other]\ndelta_theta = " + ZEROS, r"no \[mounting\] section"),
        ("[mounting]\ndelta_theta = " + ZEROS + "\ndelta_a = " + ZEROS + "\ndelta_alpha = " + ZEROS,
         r"\[mounting\] has no delta_d"),
        ("[mounting]\ndelta_theta = [0, 0, 0, 0, 0]", r"conf:2: delta_theta has 5 values, expected 6"),
        ("[mounting]\ndelta_a = [0, 0, x, 0, 0, 0]", r"conf:2: delta_a = 'x' is not a finite number"),
        ("[mounting]\ndelta_d = 0.1", r"conf:2: delta_d = '0.1' is not a list"),
        ("[mounting]\ndelta_d = " + ZEROS + "\ndelta_d = " + ZEROS, r"conf:3: delta_d is given twice"),
    ],
)
def test_bad_calibration_conf(tmp_path, body, message):
    path = tmp_path / "calibration.conf"
    path.write_text(body + "\n")
    with pytest.raises(DataError, match=message):
        read_calibration_conf(path)


def test_missing_calibration_conf(tmp_path):
    with pytest.raises(DataError, match="nothing.conf: cannot read"):
        read_calibration_conf(tmp_path / "nothing.conf")


def test_import_on_a_urdf_without_tool0(tmp_path):
    """Any URDF with UR's six joints in ur_description's layout will do: no tool0 (or flange) frame needed."""
    text = catalogue_urdf("ros_ur5").read_text()
    stripped = text[: text.index("<!-- ROS-Industrial 'flange' frame")] + "</robot>\n"
    urdf = tmp_path / "bare_ur5.urdf"
    urdf.write_text(stripped)
    assert "tool0" not in stripped and "flange" not in stripped
    kinematics = model_kinematics("ur5")
    moved = dict(kinematics.segments)
    moved["forearm"] = moved["forearm"] * pin.SE3(np.eye(3), np.array([0.3e-3, 0.0, 0.0]))
    calibration = tmp_path / "k.yaml"
    write_ur_yaml(URKinematics(moved), calibration)
    out = tmp_path / "cal.urdf"
    result = import_ur(str(urdf), calibration, out, convention="urdf")
    assert result.model == "ur5" and set(result.origins) == set(JOINTS.values())
    calibrated = read_joint_origins(out)["elbow_joint"]
    assert np.abs(calibrated.translation - moved["forearm"].translation).max() < 1e-12


def test_import_names_what_is_missing(tmp_path):
    with pytest.raises(RobotError, match=r"no joint 'shoulder_pan_joint', .*'wrist_3_joint': not a UR arm .*"
                                         r"pincal ships UR arms in that layout: ros_ur3, ros_ur3e"):
        import_ur("panda", tmp_path / "k.yaml", tmp_path / "o.urdf")
    with pytest.raises(RobotError, match="use ros_ur10, UR's own description"):
        import_ur("ur10", tmp_path / "k.yaml", tmp_path / "o.urdf")
    assert list(tmp_path.iterdir()) == []
