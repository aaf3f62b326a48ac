"""`pincal validate`: ISO 9283-style AP and RP on a simulated repeated-target campaign, against a computation here."""

from __future__ import annotations

import json
import re

import numpy as np
import pinocchio as pin
import pytest

import pincal
from conftest import regular_targets
from pincal.use.accuracy import group_targets
from pincal.cli import EXIT_OK, EXIT_USER_ERROR, main
from pincal.io.measurements_csv import write_measurements

SEED = 21


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """A calibrated UR10 (report), and a validation file: 6 targets visited 5 times each, plus 4 single visits.

    The robot's repeatability is simulated as a 20 urad jitter of the joints
    it actually reaches (readings stay the commanded ones), the tracker's
    noise as 10 um per coordinate.
    """
    directory = tmp_path_factory.mktemp("validate")
    assert main(["simulate", "ur10", "--n", "60", "--out", str(directory / "data.csv"), "--seed", str(SEED)]) == EXIT_OK
    report = directory / "report.json"
    assert main(["calibrate", "ur10", "--data", str(directory / "data.csv"), "--out", str(directory / "cal.urdf"),
                 "--report", str(report), "--quiet"]) == EXIT_OK
    robot = pincal.load_robot("ur10", "tool0")
    truth = pincal.perturbed_truth(robot, np.random.default_rng(SEED))  # the robot `pincal simulate` drew
    rng = np.random.default_rng(22)
    targets = regular_targets(robot, 10, rng)
    readings = np.vstack([np.repeat(targets[:6], 5, axis=0), targets[6:]])
    order = rng.permutation(len(readings))  # visits interleaved, as a test cycle runs
    readings = readings[order]
    reached = readings + rng.normal(0.0, 20e-6, readings.shape)
    measured = truth.measure(reached, 10e-6, rng)
    write_measurements(directory / "V.csv", robot.joint_names, readings, measured)
    return directory, report, readings, measured


def predicted_points(urdf, base: np.ndarray, point: np.ndarray, readings: np.ndarray) -> np.ndarray:
    """base * FK(q) * point from a URDF through Pinocchio: the report's contract, computed here."""
    robot = pincal.load_robot(str(urdf), "tool0")
    data = robot.chain_model.createData()
    out = []
    for q in robot.configuration(readings):
        pin.framesForwardKinematics(robot.chain_model, data, q)
        out.append((base @ data.oMf[robot.tool_frame_id].homogeneous @ np.append(point, 1.0))[:3])
    return np.array(out)


def iso_figures(measured: np.ndarray, predicted: np.ndarray, readings: np.ndarray):
    """AP per target and RP per repeated target, straight from ISO 9283's formulas."""
    _, target = np.unique(readings, axis=0, return_inverse=True)
    ap, rp = [], []
    for t in range(target.max() + 1):
        x = measured[target == t]
        centre = x.sum(axis=0) / len(x)
        commanded = predicted[target == t].sum(axis=0) / len(x)
        ap.append(np.sqrt(np.sum((centre - commanded) ** 2)))
        if len(x) > 1:
            l = np.sqrt(np.sum((x - centre) ** 2, axis=1))
            mean = l.sum() / len(l)
            rp.append(mean + 3.0 * np.sqrt(np.sum((l - mean) ** 2) / (len(l) - 1)))
    return np.array(ap), np.array(rp)


def test_validate_gives_the_iso_figures_computed_independently(campaign, capsys):
    directory, report, readings, measured = campaign
    out, html = directory / "accuracy.json", directory / "accuracy.html"
    assert main(["validate", str(report), "--data", str(directory / "V.csv"), "--report", str(out),
                 "--html", str(html)]) == EXIT_OK
    text = capsys.readouterr().out
    assert "10 targets (6 visited more than once)" in text and "RP (repeatability" in text
    figures = json.loads(out.read_text())
    document = json.loads(report.read_text())
    calibrated = predicted_points(directory / "cal.urdf", np.array(document["base_placement"]),
                                  np.array(document["tool_points"][0]), readings)
    model = document["model"]
    nominal = predicted_points(model["urdf"], np.array(model["nominal"]["base_placement"]),
                               np.array(model["nominal"]["tool_points"][0]), readings)
    points = measured[:, 0]
    for name, predicted in (("calibrated", calibrated), ("nominal", nominal)):
        ap, rp = iso_figures(points, predicted, readings)
        assert figures["AP"][name]["mean"] == pytest.approx(ap.mean(), rel=1e-9)
        assert figures["AP"][name]["max"] == pytest.approx(ap.max(), rel=1e-9)
        assert figures["AP"][name]["p95"] == pytest.approx(np.percentile(ap, 95), rel=1e-9)
        assert figures["RP"]["max"] == pytest.approx(rp.max(), rel=1e-9)
        assert figures["RP"]["mean"] == pytest.approx(rp.mean(), rel=1e-9)
        errors = np.linalg.norm(points - predicted, axis=1)
        assert figures["position_error"][name]["rms"] == pytest.approx(np.sqrt(np.mean(errors**2)), rel=1e-9)
        assert figures["position_error"][name]["max"] == pytest.approx(errors.max(), rel=1e-9)
    assert figures["targets"] == 10 and figures["repeated_targets"] == 6 and figures["rows"] == 34
    # Repeatability is the robot's (joint jitter and tracker noise), accuracy the model's.
    assert 20e-6 < figures["RP"]["mean"] < 200e-6
    assert figures["AP"]["calibrated"]["max"] < 60e-6 < 1e-3 < figures["AP"]["nominal"]["mean"]
    per_target = figures["per_target"]
    assert sorted(p["visits"] for p in per_target) == [1] * 4 + [5] * 6
    assert all(p["RP"] is None for p in per_target if p["visits"] == 1)
    page = html.read_text()
    assert page.startswith("<!DOCTYPE html>") and page.count("data:image/png;base64,") == 2
    assert not re.search(r"""(src|href)=["']https?://""", page)


def test_validate_refits_the_instrument_and_refuses_bad_input(campaign, tmp_path, capsys):
    directory, report, readings, measured = campaign
    moved = pin.SE3(pin.exp3(np.array([0.1, -0.2, 0.3])), np.array([0.5, -0.1, 0.2]))
    shifted = measured @ moved.rotation.T + moved.translation
    robot = pincal.load_robot("ur10", "tool0")
    write_measurements(tmp_path / "moved.csv", robot.joint_names, readings, shifted)
    out = tmp_path / "a.json"
    assert main(["validate", str(report), "--data", str(tmp_path / "moved.csv"), "--report", str(out),
                 "--register", "--quiet"]) == EXIT_OK
    registered = json.loads(out.read_text())
    assert registered["registered"] and registered["AP"]["calibrated"]["max"] < 60e-6
    capsys.readouterr()
    two_markers = np.concatenate([measured, measured], axis=1)
    write_measurements(tmp_path / "two.csv", robot.joint_names, readings, two_markers)
    assert main(["validate", str(report), "--data", str(tmp_path / "two.csv")]) == EXIT_USER_ERROR
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "2 marker(s), the calibration 1" in err and "two.csv" in err
    negative = ["validate", str(report), "--data", str(tmp_path / "two.csv"), "--same-target", "-1"]
    assert main(negative) == EXIT_USER_ERROR
    assert "--same-target must be a finite number" in capsys.readouterr().err


def test_visits_within_the_tolerance_are_one_target():
    rng = np.random.default_rng(23)
    targets = rng.uniform(-2, 2, (4, 6))
    readings = np.repeat(targets, 3, axis=0) + rng.uniform(-5e-5, 5e-5, (12, 6))
    np.testing.assert_array_equal(group_targets(readings, 1e-4), np.repeat(np.arange(4), 3))
    assert group_targets(readings, 1e-6).max() == 11
