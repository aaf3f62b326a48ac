"""No absolute refusal: a large, elastic robot under motion capture calibrates; data that do not fit are still refused.

The former rule refused any calibration left above 10 mm RMS. A 2.65 m
FANUC R-2000iC measured by motion capture (4 mm per coordinate), 20 mm off
its URDF and sagging under its own weight in a way no model here holds,
calibrates to above 10 mm: a real, halved error, written with exit 0.
The same campaign read in the wrong units or with the wrong tool frame is
refused, by the relative test (little gain, residuals a sizeable fraction
of the workspace) or the units check.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from pincal.campaigns.simulate import Perturbation, perturbed_truth
from pincal.cli import EXIT_OK, EXIT_USER_ERROR, main
from pincal.io.measurements_csv import write_measurements
from pincal.model.robot import load_robot

ROBOT = "fanuc_r2000ic_165f"
#: Droop of the tool [m per m^2 of horizontal reach]: an elastic arm's sag, beyond every model's reach.
SAG = 7e-3


@pytest.fixture(scope="module")
def large_robot(tmp_path_factory):
    """120 motion-capture rows (4 mm per coordinate) of a 2.65 m arm 20 mm off its URDF, sagging; the data in metres."""
    directory = tmp_path_factory.mktemp("large")
    robot = load_robot(ROBOT, "tool0")
    rng = np.random.default_rng(4)
    truth = perturbed_truth(robot, rng, Perturbation(translation=4e-3, rotation=6e-3, offset=5e-3))
    q = robot.random_joint_positions(120, rng, 0.05)
    local = (truth.measure(q) - truth.base.translation) @ truth.base.rotation  # in the URDF root frame
    local[..., 2] -= SAG * (local[..., 0] ** 2 + local[..., 1] ** 2)
    points = local @ truth.base.rotation.T + truth.base.translation + rng.normal(0.0, 4e-3, local.shape)
    write_measurements(directory / "metres.csv", robot.joint_names, q, points)
    write_measurements(directory / "millimetres.csv", robot.joint_names, q, points * 1e3)
    # The markers were on the flange, but the file's tool frame is a link earlier (joint_6 left out).
    write_measurements(directory / "five.csv", robot.joint_names[:5], q[:, :5], points)
    return directory


def calibrate(tmp_path, data, *extra: str, tool: str = "tool0") -> tuple[int, dict | None]:
    report = tmp_path / "r.json"
    code = main(["calibrate", ROBOT, "--data", str(data), "--tool", tool, "--out", str(tmp_path / "c.urdf"),
                 "--report", str(report), "--quiet", *extra])
    return code, json.loads(report.read_text()) if report.exists() else None


def test_a_large_robot_under_motion_capture_calibrates(large_robot, tmp_path, capsys):
    code, report = calibrate(tmp_path, large_robot / "metres.csv", "--cv", "5")
    assert code == EXIT_OK, capsys.readouterr().err
    assert 18e-3 < report["rms_before"] < 25e-3 and 10e-3 < report["rms_after"] < 0.7 * report["rms_before"]
    validation = report["validation"]  # a real gain, on rows the fits did not see
    assert validation["rms_calibrated"] < 0.75 * validation["rms_nominal"]
    assert not any("misses the measurements" in w for w in report["warnings"])


def test_metres_read_as_millimetres_are_refused(large_robot, tmp_path, capsys):
    """--units mm on metre data: a robot a thousand times too small for the data; --force still writes it, warned."""
    code, report = calibrate(tmp_path, large_robot / "metres.csv", "--units", "mm")
    err = capsys.readouterr().err
    assert code == EXIT_USER_ERROR and report is None and err.count("error:") == 1
    assert "misses the measurements" in err and "of the nominal model's" in err and "extent the tool moved" in err
    code, report = calibrate(tmp_path, large_robot / "metres.csv", "--units", "mm", "--force")
    assert code == EXIT_OK and any("misses the measurements" in w for w in report["warnings"])


def test_millimetres_read_as_metres_are_refused(large_robot, tmp_path, capsys):
    code, report = calibrate(tmp_path, large_robot / "millimetres.csv")
    err = capsys.readouterr().err
    assert code == EXIT_USER_ERROR and report is None and "look like millimetres" in err
    code, report = calibrate(tmp_path, large_robot / "millimetres.csv", "--units", "mm")
    assert code == EXIT_OK, capsys.readouterr().err  # stated: converted, and the same as the metre file's


def test_a_wrong_tool_frame_is_refused(large_robot, tmp_path, capsys):
    code, report = calibrate(tmp_path, large_robot / "five.csv", tool="link_5")
    err = capsys.readouterr().err
    assert code == EXIT_USER_ERROR and report is None and err.count("error:") == 1
    assert "misses the measurements" in err and "data do not fit this robot" in err


def test_a_urdf_alone_worse_than_nominal_is_refused(robots):
    """With joint errors the URDF holds the geometry alone: judged on its own held-out error and parameters."""
    from dataclasses import replace

    from pincal.campaigns.simulate import simulate_campaign
    from pincal.fit.calibration import calibrate
    from pincal.fit.validation import cross_validate
    from pincal.fit.verdict import refusals
    from pincal.model.joint_errors import Harmonic

    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(5)
    data = simulate_campaign(perturbed_truth(robot, rng, Perturbation(harmonic=1e-3)), 40, 20e-6, rng)
    result = calibrate(robot, data, joint_errors=(Harmonic(),))
    validation = cross_validate(robot, data, 4, joint_errors=(Harmonic(),))
    assert validation.errors_alone is not None and refusals(result, 0.0, validation) == []
    worse = replace(validation, errors_alone=validation.errors_nominal * 1.1)
    reasons = refusals(result, 0.0, worse)
    assert len(reasons) == 1 and reasons[0].startswith("the calibrated URDF (the geometry alone")
    geometric = result.geometric  # its lengths 8 cm off: 16 tolerances
    far = replace(result, geometric=replace(geometric, phi=geometric.phi + 0.08 * geometric.param.length_mask()))
    assert any(r.startswith("in the calibrated URDF (the geometry alone)") and "times its tolerance" in r
               for r in refusals(far, 0.0))
