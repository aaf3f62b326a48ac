"""Data valid in form but wrong in substance is refused: units, too little data, results worse than nominal."""

import json
from pathlib import Path

import numpy as np
import pytest

from pincal.cli import EXIT_OK, EXIT_USER_ERROR, main
from pincal.io.units import Units


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def campaign(tmp_path_factory) -> Path:
    """A simulated UR10 tracker campaign (40 rows)."""
    directory = tmp_path_factory.mktemp("campaign")
    assert main(["simulate", "ur10", "--n", "40", "--out", str(directory / "data.csv"), "--seed", "2",
                 "--no-collision-check"]) == EXIT_OK
    return directory / "data.csv"


def _rewritten(source: Path, target: Path, change) -> Path:
    lines = source.read_text().splitlines()
    header = lines[0].split(",")
    rows = [",".join(change(header, row.split(","))) for row in lines[1:]]
    target.write_text("\n".join([lines[0], *rows]) + "\n")
    return target


def _in_millimetres(header, cells):
    return [repr(float(c) * 1000) if h in ("x", "y", "z") else c for h, c in zip(header, cells)]


def _in_degrees(header, cells):
    return [repr(float(c) * 180 / np.pi) if h.endswith("_joint") else c for h, c in zip(header, cells)]


def _calibrate(capsys, data: Path, tmp_path: Path, *extra: str):
    out, report = tmp_path / "cal.urdf", tmp_path / "r.json"
    code, stdout, err = run(capsys, "calibrate", "ur10", "--data", str(data), "--tool", "tool0", "--out", str(out),
                            "--report", str(report), *extra)
    return code, stdout, err, out, report


@pytest.mark.parametrize("change, flag, message", [
    (_in_millimetres, ("--units", "mm"), "look like millimetres"),
    (_in_degrees, ("--angles", "deg"), "looks like degrees"),
])
def test_wrong_units_are_refused_or_converted(campaign, tmp_path, capsys, change, flag, message):
    data = _rewritten(campaign, tmp_path / "odd.csv", change)
    before = data.read_bytes()
    code, _, err, out, report = _calibrate(capsys, data, tmp_path)
    assert code == EXIT_USER_ERROR and err.count("error:") == 1 and message in err and flag[0] in err
    assert not out.exists() and not report.exists() and data.read_bytes() == before
    code, _, err, out, report = _calibrate(capsys, data, tmp_path, *flag)
    assert code == EXIT_OK, err
    converted = json.loads(report.read_text())
    reference_code, _, _, _, reference = _calibrate(capsys, campaign, tmp_path / "..")
    assert reference_code == EXIT_OK
    assert converted["rms_after"] == pytest.approx(json.loads(reference.read_text())["rms_after"], rel=1e-6)


def test_millimetres_forced_still_give_no_calibration(campaign, tmp_path, capsys):
    """--force reads the file as it is; a robot a thousand times too large then identifies nothing."""
    data = _rewritten(campaign, tmp_path / "mm.csv", _in_millimetres)
    code, _, err, out, report = _calibrate(capsys, data, tmp_path, "--force")
    assert code == EXIT_USER_ERROR and err.count("error:") == 1 and "look like millimetres" in err
    assert not out.exists() and not report.exists()


def test_another_robots_data_is_refused(campaign, tmp_path, capsys):
    """UR10 measurements calibrated as a UR5: the lengths would move by decimetres, tens of tolerances."""
    code, _, err = run(capsys, "calibrate", "ur5", "--data", str(campaign), "--tool", "tool0",
                       "--out", str(tmp_path / "a.urdf"), "--report", str(tmp_path / "r.json"))
    assert code == EXIT_USER_ERROR and err.count("error:") == 1 and "refusing to write the calibration" in err
    assert "the data do not fit this robot" in err and not (tmp_path / "a.urdf").exists()


def test_three_rows_are_refused(tmp_path, capsys):
    data = tmp_path / "few.csv"
    assert main(["simulate", "panda", "--n", "3", "--out", str(data), "--no-collision-check"]) == EXIT_OK
    code, _, err = run(capsys, "calibrate", "panda", "--data", str(data), "--out", str(tmp_path / "a.urdf"),
                       "--report", str(tmp_path / "r.json"))
    assert code == EXIT_USER_ERROR and err.count("error:") == 1 and not (tmp_path / "a.urdf").exists()
    code, _, err = run(capsys, "calibrate", "panda", "--data", str(data), "--out", str(tmp_path / "a.urdf"),
                       "--report", str(tmp_path / "r.json"), "--noise", "1e-5")
    assert code == EXIT_USER_ERROR and err.count("error:") == 1 and not (tmp_path / "a.urdf").exists()


def test_worse_than_nominal_is_refused(campaign, tmp_path, capsys):
    """A nominal robot measured with large noise: the calibrated model's uncertainty exceeds the nominal error."""
    import pincal
    from pincal.io.measurements_csv import write_measurements

    robot = pincal.load_robot("ur10", "tool0")
    rng = np.random.default_rng(0)
    q = robot.random_joint_positions(12, rng, 0.05)
    from pincal.campaigns.simulate import perturbed_truth, Perturbation

    truth = perturbed_truth(robot, rng, Perturbation(0.0, 0.0, 0.0))
    write_measurements(tmp_path / "noisy.csv", robot.joint_names, q, truth.measure(q, 2e-3, rng), None)
    code, _, err = run(capsys, "calibrate", "ur10", "--data", str(tmp_path / "noisy.csv"), "--out",
                       str(tmp_path / "a.urdf"), "--report", str(tmp_path / "r.json"))
    assert code == EXIT_USER_ERROR and "refusing to write the calibration" in err and "--force" in err
    assert not (tmp_path / "a.urdf").exists() and not (tmp_path / "r.json").exists()
    code, _, err = run(capsys, "calibrate", "ur10", "--data", str(tmp_path / "noisy.csv"), "--out",
                       str(tmp_path / "a.urdf"), "--report", str(tmp_path / "r.json"), "--force")
    assert code == EXIT_OK and "written because of --force" in err and (tmp_path / "a.urdf").exists()
    assert any("uncertainty" in w for w in json.loads((tmp_path / "r.json").read_text())["warnings"])


def test_units_convert_lengths_and_angles(robots):
    from pincal.io.measurements_csv import MeasurementTable

    robot = robots("tiago", "arm_tool_link")  # a prismatic torso and revolute joints
    n = len(robot.chain)
    table = MeasurementTable("t.csv", robot.joint_names, np.full((2, n), 10.0), np.full((2, 1, 3), 1000.0), None,
                             None, (), np.array([2, 3]))
    si = Units("mm", "deg").to_si(robot, table)
    expected = np.array([1e-2 if j.prismatic else np.deg2rad(10.0) for j in robot.chain])
    assert np.allclose(si.joint_positions, expected) and np.allclose(si.points, 1.0)
    assert Units().to_si(robot, table) is table


def test_parameters_moved_many_tolerances_are_refused(robots):
    """Joint origins 8 cm off: the fit finds them, but a robot that far from its URDF is not this URDF's robot."""
    from pincal.fit.calibration import calibrate
    from pincal.campaigns.simulate import Perturbation, perturbed_truth, simulate_campaign
    from pincal.fit.verdict import refusals

    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(3)
    truth = perturbed_truth(robot, rng, Perturbation(translation=0.08, rotation=0.0, offset=0.0))
    result = calibrate(robot, simulate_campaign(truth, 60, 20e-6, rng), prior=None)
    reasons = refusals(result, 0.0)
    assert any("from nominal" in r and "times its tolerance" in r and "do not fit this robot" in r for r in reasons)
    close = calibrate(robot, simulate_campaign(perturbed_truth(robot, rng), 60, 20e-6, rng))
    assert refusals(close, 0.0) == []
