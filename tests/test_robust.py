"""Robust losses: corrupted rows are named and do not spoil the fit."""

from dataclasses import replace

import numpy as np
import pytest

from pincal.fit.calibration import calibrate
from pincal.fit.robust import RobustLoss
from pincal.campaigns.simulate import perturbed_truth, simulate_campaign, simulate_pose_campaign


def _held_out(robot, truth, result, rng):
    new = robot.random_joint_positions(300, rng, 0.05)
    return np.sqrt(np.mean(np.sum((result.predict(new) - truth.measure(new)) ** 2, axis=-1)))


@pytest.mark.parametrize("name, tool", [("ur10", "tool0"), ("panda", "panda_link8"), ("z1", "link06")])
def test_five_percent_outliers_named_and_harmless(robots, name, tool):
    robot = robots(name, tool)
    rng = np.random.default_rng(21)
    truth = perturbed_truth(robot, rng)
    clean = simulate_campaign(truth, 100, 20e-6, rng)
    corrupted_rows = np.sort(rng.choice(100, 5, replace=False))
    points = clean.points.copy()
    kicks = rng.normal(size=(5, 3))
    points[corrupted_rows, 0] += 5e-3 * kicks / np.linalg.norm(kicks, axis=1)[:, None]
    dirty = replace(clean, points=points)
    reference = _held_out(robot, truth, calibrate(robot, clean), np.random.default_rng(0))
    plain = calibrate(robot, dirty)
    robust = calibrate(robot, dirty, robust=RobustLoss())
    assert np.array_equal(robust.outliers[0], corrupted_rows)
    assert _held_out(robot, truth, robust, np.random.default_rng(0)) < 1.3 * reference
    assert _held_out(robot, truth, plain, np.random.default_rng(0)) > 3 * reference  # least squares is spoiled
    assert robust.rms_after_inliers < 40e-6 < robust.rms_after
    # The noise, and the covariance with it, come from the inliers: bent by Huber's loss, the outliers' residuals
    # still inflated them severalfold.
    for fit in (robust, calibrate(robot, dirty, robust=RobustLoss("huber"))):
        assert 0.8 < fit.noise * fit.problem.measurements[0].sigma / 20e-6 < 1.25, fit.noise


def test_no_outliers_in_clean_data(robots):
    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(5)
    truth = perturbed_truth(robot, rng)
    result = calibrate(robot, simulate_campaign(truth, 80, 20e-6, rng), robust=RobustLoss("huber"))
    assert result.outliers[0].size == 0 and result.converged


def test_pose_outliers(robots):
    robot = robots("panda", "panda_link8")
    rng = np.random.default_rng(6)
    truth = perturbed_truth(robot, rng)
    poses = simulate_pose_campaign(truth, 80, 20e-6, 0.2e-3, rng)
    positions = poses.positions.copy()
    positions[[7, 33, 61]] += 5e-3
    result = calibrate(robot, replace(poses, positions=positions), robust=RobustLoss())
    assert result.outliers[0].tolist() == [7, 33, 61]


def test_loss_functions():
    z = np.array([0.0, 0.5, 1.0, 4.0])
    huber, cauchy = RobustLoss("huber"), RobustLoss("cauchy")
    np.testing.assert_allclose(huber.rho(z), [0.0, 0.5, 1.0, 3.0])
    np.testing.assert_allclose(huber.weight(z), [1.0, 1.0, 1.0, 0.5])
    np.testing.assert_allclose(cauchy.rho(z), np.log1p(z))
    h = 1e-7
    for loss in (huber, cauchy):
        numeric = (loss.rho(z[1:] + h) - loss.rho(z[1:] - h)) / (2 * h)
        np.testing.assert_allclose(loss.weight(z[1:]), numeric, rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError):
        RobustLoss("l1")
