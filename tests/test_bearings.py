"""Theodolite bearings: the angle model against the survey definition, its Jacobian, campaign (a) on ur10 and panda.

(a) two levelled stations 3 m from the robot, 5 arc-second noise, 60 rows,
a 1 m scale bar on the tool: the tool point of 200 new configurations is
predicted within twice what the same stations would give measuring 3D points
at the equivalent noise (5 arc seconds at the mean range), and station 2's
placement relative to station 1 lies within its stated uncertainty. Without
the bar the scale is reported as not observable.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from test_campaigns import held_out
from test_measurement_kinds import assert_jacobian, generic_phi
from pincal.fit.calibration import calibrate
from pincal.campaigns.theodolites import mean_range, scale_bar_truth, simulate_bearings, station_truths
from pincal.errors import DataError
from pincal.measurements import Bearings, MarkerDistance, PositionMeasurements
from pincal.measurements.bearing import ARCSEC, angles_of, directions_of
from pincal.model.parametrisation import parametrise
from pincal.campaigns.simulate import perturbed_truth
from pincal.transforms import rot_z

ARMS = [("ur10", "tool0"), ("panda", "panda_link8")]
#: chi-square with 6 degrees of freedom, 99.9 %: a placement error within its stated covariance.
CHI2_6 = 22.46


def test_angles_follow_the_survey_definition():
    """Hz turns the target onto the zero direction when the frame turns by it (clockwise from above); V from zenith."""
    rng = np.random.default_rng(0)
    points = rng.normal(size=(200, 3)) * [3.0, 3.0, 1.0]
    angles = angles_of(points)
    for point, (horizontal, zenith) in zip(points, angles):
        turned = rot_z(horizontal) @ point  # a clockwise reading of h: turning the target by +h about z meets x
        assert abs(turned[1]) < 1e-12 and turned[0] > 0
        assert zenith == pytest.approx(np.arccos(point[2] / np.linalg.norm(point)), abs=1e-12)
    assert np.all((angles[:, 0] >= 0) & (angles[:, 0] < 2 * np.pi))
    np.testing.assert_allclose(angles_of(np.array([[1.0, -1.0, 0.0], [0.0, 0.0, 2.0]])), [[np.pi / 4, np.pi / 2],
                                                                                       [0.0, 0.0]], atol=1e-15)
    np.testing.assert_allclose(directions_of(angles), points / np.linalg.norm(points, axis=1, keepdims=True),
                               atol=1e-12)


@pytest.mark.parametrize("name, tool", ARMS)
def test_bearing_and_scale_bar_jacobians(robots, name, tool):
    robot = robots(name, tool)
    rng = np.random.default_rng(4)
    param = parametrise(robot, 3)
    phi = generic_phi(param, rng)
    q = robot.random_joint_positions(7, rng)
    angles = angles_of(Bearings(q, np.zeros((7, 3, 2))).targets(param, phi)) + rng.normal(0, 1e-3, (7, 3, 2))
    angles[2, 1] = np.nan  # a target not sighted in one row
    angles[0, 0, 0] = 2 * np.pi - 1e-4 if angles[0, 0, 0] < 1e-4 else angles[0, 0, 0]
    model = Bearings(q, angles, 5 * ARCSEC)
    jacobian = assert_jacobian(model, param, phi)
    assert jacobian.shape == (2 * (7 * 3 - 1), param.size) and model.n_residuals == 40
    assert_jacobian(MarkerDistance(0, 2, 0.5, 1e-6), param, phi)


def test_horizontal_residual_wraps_at_zero():
    """A reading just below 2 pi against a prediction just above 0 is a small error, not a turn."""
    model = Bearings(np.zeros((1, 1)), np.array([[[2 * np.pi - 1e-5, 1.0]]]), 1.0)
    assert model._errors(np.array([[[1e-5, 1.0]]]))[0, 0] == pytest.approx(-2e-5, abs=1e-15)


def _relative(result, a: str, b: str) -> pin.SE3:
    va, vb = result.param.session(a), result.param.session(b)
    return vb.param.base_placement(vb.local(result.phi)) * va.param.base_placement(va.local(result.phi)).inverse()


def _placement_mahalanobis(result, truths) -> float:
    """Station 2 in station 1's frame: its error against the truth, in units of its propagated covariance."""
    true = truths[1].base * truths[0].base.inverse()
    def error(phi):
        moved = replace_phi(result, phi)
        return pin.log6(true.inverse() * _relative(moved, "st1", "st2")).vector
    step, columns = 1e-7, []
    for i in range(result.param.size):
        delta = np.zeros(result.param.size)
        delta[i] = step
        columns.append((error(result.param.retract(result.phi, delta))
                        - error(result.param.retract(result.phi, -delta))) / (2 * step))
    jacobian = np.column_stack(columns)
    covariance = jacobian @ result.covariance @ jacobian.T
    e = error(result.phi)
    return float(e @ np.linalg.solve(covariance, e))


def replace_phi(result, phi):
    from dataclasses import replace

    return replace(result, phi=phi)


@pytest.mark.parametrize("name, tool", ARMS)
def test_a_two_theodolites_and_a_scale_bar(robots, name, tool):
    robot = robots(name, tool)
    rng = np.random.default_rng(3)
    truth = scale_bar_truth(perturbed_truth(robot, rng), 1.0, 1, rng)
    truths = station_truths(truth, 2, rng)
    models = simulate_bearings(truths, 60, 5 * ARCSEC, rng)
    result = calibrate(robot, models, known_distances=(MarkerDistance(1, 2, 1.0),))
    assert result.converged and result.scale_observable and 0.7 < result.noise < 1.3
    q = models[0].joint_positions
    equivalent = 5 * ARCSEC * mean_range(truths, q)
    points = [PositionMeasurements(q, t.measure(q, equivalent, rng), equivalent, session=f"st{k + 1}")
              for k, t in enumerate(truths)]
    reference = held_out(robot, truths[0], calibrate(robot, points), 0, "st1")
    assert held_out(robot, truths[0], result, 0, "st1") < 2 * reference
    assert _placement_mahalanobis(result, truths) < CHI2_6

    unscaled = calibrate(robot, models)
    assert unscaled.converged and not unscaled.scale_observable
    assert held_out(robot, truths[0], unscaled, 0, "st1", scale=True) < 2 * reference  # right but for the scale


def test_one_station_has_no_start(robots):
    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(5)
    models = simulate_bearings(station_truths(perturbed_truth(robot, rng, n_markers=2), 1, rng), 20, 1e-5, rng)
    with pytest.raises(DataError, match="two stations or more"):
        calibrate(robot, models)


def test_bearing_rows_round_trip_through_the_file(tmp_path, robots):
    """Written bearing rows read back bit for bit, stations as sessions; degrees convert on reading."""
    from pincal.campaigns.campaign_csv import write_campaign
    from pincal.measurements.data_files import load_campaign, parse_data_argument

    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(6)
    models = simulate_bearings(station_truths(perturbed_truth(robot, rng, n_markers=2), 2, rng), 12, 1e-5, rng)
    angles = np.array(models[1].angles)
    angles[3, 1] = np.nan
    models[1] = Bearings(models[1].joint_positions, angles, models[1].sigma, session="st2")
    path = tmp_path / "stations.csv"
    write_campaign(path, robot.joint_names, models)
    back = load_campaign(robot, [parse_data_argument(f"{path}:arcsec=2", 1e-5, 0.1, "frame-in-instrument")]).models
    assert [m.session for m in back] == ["st1", "st2"]
    for mine, theirs in zip(models, back):
        assert isinstance(theirs, Bearings) and theirs.sigma == pytest.approx(2 * ARCSEC, rel=1e-15)
        np.testing.assert_array_equal(theirs.angles, mine.angles)
        np.testing.assert_array_equal(theirs.joint_positions, mine.joint_positions)
    degrees = tmp_path / "degrees.csv"
    text = path.read_text().splitlines()
    header = text[0].split(",")
    rows = [line.split(",") for line in text[1:]]
    angle_columns = [i for i, name in enumerate(header) if name.startswith(("hz", "zenith"))]
    for row in rows:
        for i in angle_columns:
            row[i] = repr(float(row[i]) * 180 / np.pi) if row[i] else ""
    degrees.write_text("\n".join([text[0]] + [",".join(r) for r in rows]) + "\n")
    back = load_campaign(robot, [parse_data_argument(f"{degrees}:angles=deg", 1e-5, 0.1, "frame-in-instrument")],
                         force=True).models
    # The joints read in degrees too (angles=deg), so only the angle columns are compared.
    np.testing.assert_allclose(back[1].angles, models[1].angles, rtol=1e-14, atol=1e-15)


def test_theodolite_on_the_command_line(capsys, tmp_path):
    from test_campaign_cli import assert_refused, calibrate, run

    data = tmp_path / "stations.csv"
    code, out, err = run(capsys, "simulate", "ur10", "--tool", "tool0", "--out", data, "--no-collision-check",
                         "--instrument", "theodolite", "--n", "60", "--length", "1", "--seed", "2")
    assert code == 0 and "--scale-bar 2,3,1 " in out and "rad" in out, err
    lines = data.read_text().splitlines()
    cells = lines[11].split(",")
    cells[6] = repr(float(cells[6]) + 2e-3)  # hz1 of file line 12 off by 400 arc seconds: a mis-sighting
    spoiled = tmp_path / "spoiled.csv"
    spoiled.write_text("\n".join(lines[:11] + [",".join(cells)] + lines[12:]) + "\n")
    code, report, _, err = calibrate(capsys, tmp_path, "ur10", "--tool", "tool0", "--data", f"{spoiled}:arcsec=5",
                                     "--scale-bar", "2,3,1", "--robust", "huber")
    assert code == 0 and [o["line"] for o in report["outliers"]] == [12], err
    code, report, _, err = calibrate(capsys, tmp_path, "ur10", "--tool", "tool0", "--data", f"{data}:arcsec=5",
                                     "--scale-bar", "2,3,1", "--cv", "3")
    assert code == 0, err
    assert report["scale_identifiable"] is True and report["sessions"]
    # Held out: the measured direction at the predicted range, so the scatter is 5 arcsec at ~3 m (73 um).
    assert report["validation"]["folds"] == 3 and report["validation"]["rms_calibrated"] < 2e-4
    code, report, out, err = calibrate(capsys, tmp_path, "ur10", "--tool", "tool0", "--data", f"{data}:arcsec=5",
                                       "--force")
    assert code == 0 and report["scale_identifiable"] is False and "cannot tell the overall scale" in out, err
    for fragments, args in (
        (["--scale-bar", "two different markers"], ("--scale-bar", "2,2,1")),
        (["--scale-bar takes J,K,D"], ("--scale-bar", "0,2,1")),
        (["arcsec must be a positive number of arc seconds"], ()),
    ):
        suffix = ":arcsec=-1" if not args else ":arcsec=5"
        assert_refused(capsys, tmp_path, fragments, "ur10", "--tool", "tool0", "--data", f"{data}{suffix}", *args)
    bad = tmp_path / "half.csv"
    lines = data.read_text().splitlines()
    bad.write_text("\n".join([lines[0].replace("zenith3", "other")] + lines[1:]) + "\n")
    assert_refused(capsys, tmp_path, ["half.csv", "line 1", "'hz3'", "'zenith3'"], "ur10", "--tool", "tool0",
                   "--data", bad)
