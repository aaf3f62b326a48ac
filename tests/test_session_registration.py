"""`pincal validate --register base,tool`: a calibration checked on another session, markers re-mounted.

The second session's instrument stands elsewhere and its markers were taken
off and put back (two of them now, against one at the calibration). Refitting
base and markers on the calibrated kinematics must give what a fresh fit of
that session's base and markers gives: here computed independently, with
the calibration's whole model (geometry and harmonics) written as a URDF
driven by the corrected readings, and the fit of base and tool alone.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from pincal.campaigns.kinds import session_truths
from pincal.campaigns.simulate import Perturbation, perturbed_truth
from pincal.cli import EXIT_OK, EXIT_USER_ERROR, main
from pincal.fit.calibration import fit_base_and_tool
from pincal.io.measurements_csv import write_measurements
from pincal.io.urdf_export import write_corrected_urdf
from pincal.measurements import PositionMeasurements
from pincal.model.robot import load_robot
from pincal.use.calibration_file import read_calibration

NOISE = 20e-6


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    """A UR10 with 1 mrad harmonics calibrated on day 1 (one marker); day 2: tracker moved, two markers re-mounted."""
    directory = tmp_path_factory.mktemp("sessions")
    robot = load_robot("ur10", "tool0")
    rng = np.random.default_rng(7)
    truth = perturbed_truth(robot, rng, Perturbation(harmonic=1e-3))
    q1 = robot.random_joint_positions(70, rng, 0.05)
    write_measurements(directory / "day1.csv", robot.joint_names, q1, truth.measure(q1, NOISE, rng))
    day2 = session_truths(replace(truth, tool_points=np.zeros((2, 3))), 2, rng, remounted=True)[1]
    q2 = robot.random_joint_positions(50, rng, 0.05)
    points = day2.measure(q2, NOISE, rng)
    write_measurements(directory / "day2.csv", robot.joint_names, q2, points)
    assert main(["calibrate", "ur10", "--data", str(directory / "day1.csv"), "--out", str(directory / "cal.urdf"),
                 "--report", str(directory / "r.json"), "--quiet"]) == EXIT_OK
    return directory, robot, q2, points


def fresh_fit_rms(urdf, readings, points) -> float:
    """RMS [m] after fitting only base and markers to the rows, on the geometry of ``urdf`` driven by ``readings``."""
    fitted = fit_base_and_tool(load_robot(str(urdf), "tool0"), PositionMeasurements(readings, points, NOISE))
    return fitted.rms_after


def test_register_base_and_tool_is_a_fresh_fit_of_the_session(sessions, tmp_path, capsys):
    directory, robot, q2, points = sessions
    out = tmp_path / "accuracy.json"
    assert main(["validate", str(directory / "r.json"), "--data", str(directory / "day2.csv"),
                 "--register", "base,tool", "--report", str(out)]) == EXIT_OK
    assert "refitted per model on this data: measurement frame placement and marker points" in capsys.readouterr().out
    figures = json.loads(out.read_text())
    assert figures["registered"] and figures["refitted"] == ["measurement frame placement", "marker points"]
    # The whole model, independently: its joint placements as a URDF, driven by reading + correction(reading).
    calibration = read_calibration(directory / "r.json")
    assert calibration.correction.as_document()["kind"] == "joint-errors"
    origins = {j.name: robot.urdf.joint_origins[j.name] * robot.chain_model.jointPlacements[j.index].inverse() * p
               for j, p in zip(robot.chain, calibration.joint_placements)}
    write_corrected_urdf(robot.urdf_path, tmp_path / "whole.urdf", origins)
    whole = fresh_fit_rms(tmp_path / "whole.urdf", calibration.model_angles(q2), points)
    assert figures["position_error"]["calibrated"]["rms"] == pytest.approx(whole, rel=1e-6)
    assert whole < 1.2 * np.sqrt(3) * NOISE  # the calibration carries over to the new session
    nominal = fresh_fit_rms(robot.urdf_path, q2, points)
    assert figures["position_error"]["nominal"]["rms"] == pytest.approx(nominal, rel=1e-6)
    alone = fresh_fit_rms(directory / "cal.urdf", q2, points)  # the URDF written, loaded alone
    assert figures["position_error"]["geometry_alone"]["rms"] == pytest.approx(alone, rel=1e-6)
    assert whole < 0.2 * alone < 0.2 * nominal


def test_without_refitting_the_markers_the_session_cannot_be_judged(sessions, tmp_path, capsys):
    directory, *_ = sessions
    base = ["validate", str(directory / "r.json"), "--data", str(directory / "day2.csv")]
    assert main(base + ["--register"]) == EXIT_USER_ERROR
    err = capsys.readouterr().err
    assert err.count("error:") == 1 and "2 marker(s), the calibration 1" in err and "--register base,tool" in err
    assert main(base + ["--register", "base,markers"]) == EXIT_USER_ERROR
    assert "--register takes base, tool or base,tool" in capsys.readouterr().err
