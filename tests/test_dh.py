"""DH export: the exported table, rebuilt here on its own, reproduces the calibrated model.

And what doubles cannot carry as DH is refused.
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
import yaml

import pincal
from pincal.use.calibrated import CalibratedRobot, ModelFit
from pincal.cli import EXIT_OK, EXIT_USER_ERROR, main
from pincal.use.dh import dh_table
from pincal.errors import RobotError
from pincal.report.dh_table import dh_document
from pincal.model.joint_correction import NoCorrection

ARMS = [("ur10", "tool0"), ("fanuc_r2000ic_165f", "tool0")]


@pytest.fixture(scope="module", params=ARMS, ids=[a for a, _ in ARMS])
def calibrated(request, robots) -> CalibratedRobot:
    """A pincal calibration of a simulated robot (60 tracker rows, 10 um)."""
    robot = robots(*request.param)
    rng = np.random.default_rng(11)
    truth = pincal.perturbed_truth(robot, rng)
    return pincal.calibrate(robot, pincal.simulate_campaign(truth, 60, 10e-6, rng)).calibrated_robot()


def _rot(axis: int, angle: float) -> np.ndarray:
    out = np.eye(4)
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out[i, i], out[i, j], out[j, i], out[j, j] = c, -s, s, c
    return out


def _trans(axis: int, length: float) -> np.ndarray:
    out = np.eye(4)
    out[axis, 3] = length
    return out


def _placement(entry: dict, to_metres: float, to_radians: float) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = pin.rpy.rpyToMatrix(*(np.array(entry["rpy"]) * to_radians))
    out[:3, 3] = np.array(entry["xyz"]) * to_metres
    return out


def table_forward(document: dict, readings: np.ndarray) -> np.ndarray:
    """The tool frame in the URDF root frame from the exported document alone (its own units and formula)."""
    to_metres = 1e-3 if document["units"]["length"] == "mm" else 1.0
    to_radians = np.pi / 180 if document["units"]["angle"] == "deg" else 1.0
    base = _placement(document["base"], to_metres, to_radians)
    tool = _placement(document["tool"], to_metres, to_radians)
    out = []
    for row in readings:
        pose = base.copy()
        for joint, reading in zip(document["joints"], row):
            prismatic = joint["type"] == "prismatic"
            q = reading + joint["encoder_offset"] * (to_metres if prismatic else to_radians)
            theta = joint["theta"] * to_radians + (0.0 if prismatic else q)
            d = joint["d"] * to_metres + (q if prismatic else 0.0)
            a, alpha = joint["a"] * to_metres, joint["alpha"] * to_radians
            if document["convention"] == "classic":
                pose = pose @ _rot(2, theta) @ _trans(2, d) @ _trans(0, a) @ _rot(0, alpha)
            else:
                pose = pose @ _rot(0, alpha) @ _trans(0, a) @ _rot(2, theta) @ _trans(2, d)
        out.append(pose @ tool)
    return np.array(out)


def model_forward(calibrated: CalibratedRobot, readings: np.ndarray) -> np.ndarray:
    robot = calibrated.robot
    model = calibrated.chain_model()
    data = model.createData()
    out = []
    for q in robot.configuration(readings):
        pin.framesForwardKinematics(model, data, q)
        out.append(data.oMf[robot.tool_frame_id].homogeneous.copy())
    return np.array(out)


@pytest.mark.parametrize("convention", ["classic", "modified"])
@pytest.mark.parametrize("units", ["m-rad", "mm-deg"])
def test_exported_table_reproduces_the_calibrated_model(calibrated, convention, units):
    table = dh_table(calibrated, convention)
    robot = calibrated.robot
    document = json.loads(json.dumps(dh_document(table, units, robot.source, robot.tool_frame, "report.json")))
    readings = robot.random_joint_positions(200, np.random.default_rng(12))
    mine, reference = table_forward(document, readings), model_forward(calibrated, readings)
    assert np.linalg.norm(mine[:, :3, 3] - reference[:, :3, 3], axis=1).max() < 1e-9
    assert np.abs(mine[:, :3, :3] - reference[:, :3, :3]).max() < 1e-9
    assert table.check_position < 1e-9 and table.check_orientation < 1e-9
    np.testing.assert_allclose(table.forward(readings), reference, atol=1e-9)
    offsets = [j["encoder_offset"] for j in document["joints"]]
    scale = 180 / np.pi if units == "mm-deg" else 1.0
    np.testing.assert_allclose(offsets, calibrated.encoder_offsets * scale, rtol=1e-15)
    assert any(abs(o) > 1e-5 for o in offsets)  # the calibrated encoder offsets are in the table


def test_nominal_ur10_table_is_urs_own(robots):
    """UR's published DH of the UR10 (d1, a2, a3, d4, d5, d6), up to the signs of its frame choices."""
    robot = robots("ur10", "tool0")
    fit = ModelFit(pin.SE3.Identity(), np.zeros((1, 3)))
    nominal = CalibratedRobot(robot, tuple(robot.nominal_placements()), np.zeros(6), NoCorrection(), fit, fit)
    rows = dh_table(nominal, "classic").rows
    np.testing.assert_allclose([abs(r.d) for r in rows], [0.1273, 0, 0, 0.163941, 0.1157, 0.0922], atol=1e-9)
    np.testing.assert_allclose([abs(r.a) for r in rows], [0, 0.612, 0.5723, 0, 0, 0], atol=1e-9)
    np.testing.assert_allclose([abs(r.alpha) for r in rows], [np.pi / 2, 0, 0, np.pi / 2, np.pi / 2, 0], atol=1e-8)


def nearly_parallel(robots) -> CalibratedRobot:
    """A UR10 whose elbow axis is tilted 1e-10 rad toward the upper arm: the common normal lies ~6e9 m away."""
    robot = robots("ur10", "tool0")
    placements = list(robot.nominal_placements())
    elbow = robot.joint_names.index("elbow_joint")
    placements[elbow] = placements[elbow] * pin.SE3(pin.exp3(np.array([1e-10, 0.0, 0.0])), np.zeros(3))
    fit = ModelFit(pin.SE3.Identity(), np.zeros((1, 3)))
    return CalibratedRobot(robot, tuple(placements), np.zeros(6), NoCorrection(), fit, fit)


def test_nearly_parallel_axes_beyond_what_doubles_carry_are_refused(robots):
    with pytest.raises(RobotError) as info:
        dh_table(nearly_parallel(robots), "classic")
    message = str(info.value)
    assert "cannot be written as classic DH to 1e-09 m" in message and "common normal lies" in message
    assert "the axes of 'shoulder_lift_joint' and 'elbow_joint' are 1e-10 rad from parallel" in message
    assert "\n" not in message


def test_dh_command_writes_yaml_and_json_and_refuses_cleanly(tmp_path, capsys):
    directory = tmp_path
    assert main(["simulate", "ur10", "--n", "40", "--out", str(directory / "d.csv"), "--seed", "5"]) == EXIT_OK
    report = directory / "report.json"
    assert main(["calibrate", "ur10", "--data", str(directory / "d.csv"), "--out", str(directory / "c.urdf"),
                 "--report", str(report), "--quiet"]) == EXIT_OK
    capsys.readouterr()
    assert main(["dh", str(report), "--out", str(directory / "dh.yaml")]) == EXIT_OK
    out = capsys.readouterr().out
    assert "classic DH of ur10 to tool0 (m, rad)" in out and "checked on 200 configurations" in out
    document = yaml.safe_load((directory / "dh.yaml").read_text())
    assert [j["name"] for j in document["joints"]][0] == "shoulder_pan_joint"
    assert main(["dh", str(report), "--out", str(directory / "mdh.json"), "--convention", "modified",
                 "--units", "mm-deg", "--quiet"]) == EXIT_OK
    modified = json.loads((directory / "mdh.json").read_text())
    assert modified["units"] == {"length": "mm", "angle": "deg"} and modified["convention"] == "modified"
    calibrated = pincal.load_robot("ur10", "tool0")
    readings = calibrated.random_joint_positions(20, np.random.default_rng(0))
    np.testing.assert_allclose(table_forward(modified, readings), table_forward(document, readings), atol=1e-9)
    capsys.readouterr()
    assert main(["dh", str(report), "--out", str(directory / "dh.txt")]) == EXIT_USER_ERROR
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "unknown format '.txt'" in err and len(err.strip().splitlines()) == 1
