"""`pincal compensate` and the CALIBRATION file it reads: formats, exit statuses, every error path."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from conftest import regular_targets
from pincal.cli import EXIT_NOT_CONVERGED, EXIT_OK, EXIT_USER_ERROR, main
from pincal.use.compensation import compensate, solve_pose
from pincal.errors import DataError
from pincal.use.calibration_file import read_calibration


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def calibration(tmp_path_factory) -> Path:
    """A UR10 calibrated from a simulated 60-row campaign, from a copy of its URDF: the report."""
    directory = tmp_path_factory.mktemp("calibration")
    from pincal.model.robot import resolve_urdf

    urdf = directory / "ur10.urdf"
    shutil.copy(resolve_urdf("ur10"), urdf)
    assert main(["simulate", str(urdf), "--tool", "tool0", "--n", "60", "--out", str(directory / "data.csv"),
                 "--seed", "3"]) == EXIT_OK
    assert main(["calibrate", str(urdf), "--tool", "tool0", "--data", str(directory / "data.csv"), "--out",
                 str(directory / "cal.urdf"), "--report", str(directory / "report.json"), "--quiet"]) == EXIT_OK
    return directory / "report.json"


def regular_configurations(robot, count: int, seed: int) -> np.ndarray:
    """Configurations away from singularities."""
    return regular_targets(robot, count, np.random.default_rng(seed))


def write_csv(path: Path, header: list[str], rows) -> Path:
    with path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(header)
        writer.writerows(rows)
    return path


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open() as stream:
        rows = list(csv.reader(stream))
    return rows[0], np.array([[float(c) if c else np.nan for c in row] for row in rows[1:]])


def test_calibration_file_rebuilds_the_models_bit_for_bit(calibration):
    from pincal.use.calibrated import CalibratedRobot

    calibrated = read_calibration(calibration)
    document = json.loads(calibration.read_text())["model"]
    assert document["format"] == 1 and document["joint_correction"] == {"kind": "none"}
    for placement, stored in zip(calibrated.joint_placements, document["joint_placements"]):
        assert placement.homogeneous.tolist() == stored
    report = json.loads(calibration.read_text())
    assert calibrated.calibrated.base_placement.homogeneous.tolist() == report["base_placement"]
    assert calibrated.calibrated.tool_points.tolist() == report["tool_points"]
    # The calibrated URDF written beside it drives the same kinematics as the rebuilt model.
    from pincal.model.robot import load_robot

    urdf_robot = load_robot(calibration.parent / "cal.urdf", "tool0")
    q = urdf_robot.random_joint_positions(20, np.random.default_rng(0))
    mine = calibrated.tool_poses(q)
    data = urdf_robot.chain_model.createData()
    for pose, configuration in zip(mine, urdf_robot.configuration(q)):
        pin.framesForwardKinematics(urdf_robot.chain_model, data, configuration)
        np.testing.assert_allclose(pose, data.oMf[urdf_robot.tool_frame_id].homogeneous, atol=1e-12)
    assert isinstance(calibrated, CalibratedRobot)


def test_joint_targets_out_of_limits_are_named_by_line_and_the_rest_come_out(calibration, tmp_path, capsys):
    calibrated = read_calibration(calibration)
    robot = calibrated.robot
    targets = regular_configurations(robot, 12, 0)
    bad = targets[5].copy()
    bad[2] = 3.3  # the elbow's limits are +-pi
    rows = np.vstack([targets[:5], bad[None], targets[5:]])
    source = write_csv(tmp_path / "T.csv", [*robot.joint_names, "comment"], [[*r, "x"] for r in rows.tolist()])
    out, report = tmp_path / "C.csv", tmp_path / "summary.json"
    code, stdout, stderr = run(capsys, "compensate", calibration, "--targets", source, "--out", out, "--report", report)
    assert code == EXIT_NOT_CONVERGED
    assert f"{source}, line 7: not reached: joint target outside the joint limits: 'elbow_joint' = 3.3 rad" in stderr
    assert "note: ignoring columns comment" in stderr
    assert stderr.strip().splitlines()[-1].startswith("error: 1 of 13 targets not reached")
    header, table = read_csv(out)
    names = list(robot.joint_names)
    assert header == ["line", *names, *(f"correction_{n}" for n in names), "residual_position", "residual_orientation"]
    assert table[:, 0].tolist() == [2, 3, 4, 5, 6, 8, 9, 10, 11, 12, 13, 14]
    expected = compensate(calibrated, targets)
    np.testing.assert_array_equal(table[:, 1:7], expected.commands)  # written at full precision
    np.testing.assert_array_equal(table[:, 7:13], expected.corrections)
    assert table[:, 13].max() <= 1e-9 and table[:, 14].max() <= 1e-9
    assert "compensated 12 of 13 joint targets" in stdout and "correction per joint" in stdout
    summary = json.loads(report.read_text())
    assert summary["reached"] == 12 and summary["not_reached"][0]["line"] == 7 and not summary["large_corrections"]
    assert summary["uncompensated"]["position_rms"] > 1e-4
    assert summary["corrections"][0]["rms"] == pytest.approx(np.sqrt(np.mean(expected.corrections[:, 0] ** 2)))

    good = write_csv(tmp_path / "good.csv", names, targets.tolist())
    assert run(capsys, "compensate", calibration, "--targets", good, "--out", tmp_path / "C2.csv")[0] == EXIT_OK


def test_pose_targets_in_the_measurement_frame_with_seeds_and_along_a_path(calibration, tmp_path, capsys):
    calibrated = read_calibration(calibration)
    robot = calibrated.robot
    configurations = regular_configurations(robot, 10, 1)
    base = calibrated.calibrated.base_placement.homogeneous
    poses = base @ calibrated.tool_poses(configurations)
    quaternions = np.array([pin.Quaternion(p[:3, :3]).coeffs() for p in poses])
    seeds = configurations + 0.01
    header = [*robot.joint_names, "x", "y", "z", "qx", "qy", "qz", "qw"]
    rows = np.hstack([seeds, poses[:, :3, 3], quaternions])
    source = write_csv(tmp_path / "poses.csv", header, rows.tolist())
    out = tmp_path / "C.csv"
    code, _, stderr = run(capsys, "compensate", calibration, "--targets", source, "--out", out,
                          "--frame", "measurement")
    assert code == EXIT_OK, stderr
    _, table = read_csv(out)
    np.testing.assert_allclose(table[:, 1:7], configurations, atol=1e-7)
    expected = solve_pose(calibrated, poses, seeds, frame="measurement")  # (the file's quaternions round to 1e-16)
    np.testing.assert_allclose(table[:, 1:7], expected.commands, atol=1e-12, rtol=0)

    # A path: no seed columns, each row from the previous; roll-pitch-yaw orientations.
    sweep = np.linspace(0, 1, 30)[:, None] * [0.5, 0.3, -0.4, 0.4, 0.3, 0.6]
    along = np.array([0.1, -1.2, 1.4, -1.5, 1.2, 0.3]) + sweep
    tool = calibrated.tool_poses(along)
    rpy = np.array([pin.rpy.matrixToRpy(p[:3, :3]) for p in tool])
    path = write_csv(tmp_path / "path.csv", ["x", "y", "z", "phix", "phiy", "phiz"],
                     np.hstack([tool[:, :3, 3], rpy]).tolist())
    code, _, err = run(capsys, "compensate", calibration, "--targets", path, "--out", out)
    assert code == EXIT_USER_ERROR and "--seed-from previous needs --start" in err
    start = ",".join(repr(float(v)) for v in along[0] + 0.01)
    code, _, err = run(capsys, "compensate", calibration, "--targets", path, "--out", out, "--start", start)
    assert code == EXIT_OK, err
    np.testing.assert_allclose(read_csv(out)[1][:, 1:7], along, atol=1e-7)


def test_pose_targets_out_of_reach_are_named(calibration, tmp_path, capsys):
    calibrated = read_calibration(calibration)
    configurations = regular_configurations(calibrated.robot, 3, 2)
    poses = calibrated.tool_poses(configurations)
    poses[1, 0, 3] += 3.0
    quaternions = np.array([pin.Quaternion(p[:3, :3]).coeffs() for p in poses])
    rows = np.hstack([configurations, poses[:, :3, 3], quaternions])
    source = write_csv(tmp_path / "far.csv", [*calibrated.joint_names, "x", "y", "z", "qx", "qy", "qz", "qw"],
                       rows.tolist())
    code, _, err = run(capsys, "compensate", calibration, "--targets", source, "--out", tmp_path / "C.csv")
    assert code == EXIT_NOT_CONVERGED
    assert f"{source}, line 3: not reached: out of reach: the closest pose found is" in err
    assert read_csv(tmp_path / "C.csv")[1][:, 0].tolist() == [2, 4]


def _error(capsys, *argv) -> str:
    code, out, err = run(capsys, *argv)
    assert code == EXIT_USER_ERROR, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in err
    return lines[0]


def test_bad_inputs_are_refused_with_one_line(calibration, tmp_path, capsys):
    calibrated = read_calibration(calibration)
    names = list(calibrated.joint_names)
    q = regular_configurations(calibrated.robot, 2, 3)
    good = write_csv(tmp_path / "T.csv", names, q.tolist())
    out = tmp_path / "C.csv"
    assert "only for pose targets" in _error(capsys, "compensate", calibration, "--targets", good, "--out", out,
                                             "--frame", "measurement")
    assert "refusing to overwrite the input" in _error(capsys, "compensate", calibration, "--targets", good,
                                                       "--out", good)
    degrees = write_csv(tmp_path / "deg.csv", names, np.degrees(q).tolist())
    message = _error(capsys, "compensate", calibration, "--targets", degrees, "--out", out)
    assert "deg.csv, line" in message and "looks like degrees" in message
    missing = write_csv(tmp_path / "missing.csv", names[:-1], q[:, :-1].tolist())
    assert "no column for chain joint(s) 'wrist_3_joint'" in _error(capsys, "compensate", calibration, "--targets",
                                                                    missing, "--out", out)
    text = write_csv(tmp_path / "text.csv", names, [[*q[0, :5], "abc"]])
    assert "text.csv, line 2, column 'wrist_3_joint': 'abc' is not a finite number" in _error(
        capsys, "compensate", calibration, "--targets", text, "--out", out)
    poses = calibrated.tool_poses(q)
    millimetres = write_csv(tmp_path / "mm.csv", ["x", "y", "z", "qx", "qy", "qz", "qw"],
                            [[*(p[:3, 3] * 1e3), 0, 0, 0, 1] for p in poses])
    assert "look like millimetres" in _error(capsys, "compensate", calibration, "--targets", millimetres, "--out", out)
    norm = write_csv(tmp_path / "norm.csv", ["x", "y", "z", "qx", "qy", "qz", "qw"], [[0.5, 0.2, 0.3, 0, 0, 0, 2]])
    assert "quaternion norm 2 is not 1" in _error(capsys, "compensate", calibration, "--targets", norm, "--out", out)
    partial = write_csv(tmp_path / "partial.csv", [names[0], "x", "y", "z", "qx", "qy", "qz", "qw"],
                        [[0.1, 0.5, 0.2, 0.3, 0, 0, 0, 1]])
    assert "seed columns need every chain joint" in _error(capsys, "compensate", calibration, "--targets", partial,
                                                           "--out", out)
    assert not out.exists()


def test_calibration_files_that_cannot_be_used_are_refused(calibration, tmp_path, capsys):
    names = list(read_calibration(calibration).joint_names)
    targets = write_csv(tmp_path / "T.csv", names, [[0.1, -1.0, 1.0, -1.0, 1.0, 0.1]])
    out = tmp_path / "C.csv"
    report = json.loads(calibration.read_text())
    old = tmp_path / "old.json"
    old.write_text(json.dumps({k: v for k, v in report.items() if k != "model"}))
    assert "no 'model' section" in _error(capsys, "compensate", old, "--targets", targets, "--out", out)
    broken = tmp_path / "broken.json"
    broken.write_text(calibration.read_text()[:200])
    assert "not a calibration report (invalid JSON" in _error(capsys, "compensate", broken, "--targets", targets,
                                                             "--out", out)
    damaged = json.loads(calibration.read_text())
    damaged["model"]["joint_placements"][2][0][0] = 2.0
    bad = tmp_path / "damaged.json"
    bad.write_text(json.dumps(damaged))
    assert "'joint_placements'[2]: not a rigid transform" in _error(capsys, "compensate", bad, "--targets", targets,
                                                                    "--out", out)
    # The nominal URDF moved: --urdf finds it; a different file is refused by its hash.
    moved = json.loads(calibration.read_text())
    moved["model"]["urdf"] = str(tmp_path / "gone.urdf")
    elsewhere = tmp_path / "moved.json"
    elsewhere.write_text(json.dumps(moved))
    assert "does not exist (give its new place with --urdf)" in _error(capsys, "compensate", elsewhere, "--targets",
                                                                       targets, "--out", out)
    copy = tmp_path / "ur10_copy.urdf"
    shutil.copy(calibration.parent / "ur10.urdf", copy)
    assert run(capsys, "compensate", elsewhere, "--targets", targets, "--out", out, "--urdf", copy)[0] == EXIT_OK
    copy.write_text(copy.read_text().replace("<robot", "<!-- edited -->\n<robot", 1))
    assert "is not the file the calibration started from" in _error(capsys, "compensate", elsewhere, "--targets",
                                                                    targets, "--out", tmp_path / "C3.csv",
                                                                    "--urdf", copy)
    with pytest.raises(DataError, match="unknown kind"):
        unknown = json.loads(calibration.read_text())
        unknown["model"]["joint_correction"] = {"kind": "thermal"}
        path = tmp_path / "unknown.json"
        path.write_text(json.dumps(unknown))
        read_calibration(path)


def test_summary_names_large_corrections_and_unreached_rows(robots):
    from pincal.use.compensation import Compensation
    from pincal.report.compensation import compensation_dict, compensation_text

    robot = robots("ur10", "tool0")
    references = np.zeros((3, 6))
    commands = np.array([[1e-3] * 6, [0.08] + [0.0] * 5, [np.nan] * 6])
    zeros = np.zeros(3)
    compensation = Compensation(commands, references, zeros, zeros, np.full(3, 2e-3), np.full(3, 1e-3),
                                (None, None, "out of reach: far"))
    summary = compensation_dict(compensation, robot, np.array([2, 5, 9]), "joints")
    assert summary["large_corrections"] == [5]
    assert summary["not_reached"] == [{"line": 9, "reason": "out of reach: far"}]
    assert summary["corrections"][0]["max_abs"] == 0.08
    assert summary["corrections"][0]["rms"] == pytest.approx(np.sqrt((1e-6 + 0.08**2) / 2))
    text = compensation_text(summary, "T.csv", "C.csv")
    assert "compensated 2 of 3 joint targets" in text and "above 50 mrad (lines 5)" in text
