"""Pose measurements, priors, the damped solver and cross-validation."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pincal.fit.calibration import calibrate
from pincal.errors import DataError
from pincal.measurements import PoseMeasurements, PositionMeasurements
from pincal.model.parametrisation import parametrise
from pincal.fit.prior import DEFAULT_PRIOR, Prior
from pincal.fit.result import predict_points
from pincal.campaigns.simulate import Perturbation, perturbed_truth, simulate_campaign, simulate_pose_campaign
from pincal.fit.validation import cross_validate, held_out

POSE_ARMS = [("ur10", "tool0", 30), ("panda", "panda_link8", 34), ("tiago", "arm_tool_link", 36)]


@pytest.mark.parametrize("name, tool, identifiable", POSE_ARMS)
def test_pose_calibration_recovers_the_truth(robots, name, tool, identifiable):
    robot = robots(name, tool)
    rng = np.random.default_rng(11)
    truth = perturbed_truth(robot, rng)
    poses = simulate_pose_campaign(truth, 60, 20e-6, 0.2e-3, rng)
    result = calibrate(robot, poses)
    assert result.converged
    assert result.identifiability.n_identifiable == identifiable
    assert 0.7 < result.noise < 1.3  # residuals as large as the simulated noise, no larger
    new = robot.random_joint_positions(200, rng, 0.05)
    positions, _ = truth.measure_poses(new)
    error = np.linalg.norm(predict_points(result.param, result.phi, new)[:, 0] - positions, axis=1)
    assert np.sqrt(np.mean(error**2)) < 20e-6
    assert result.rms_before > 20 * result.rms_after
    assert result.orientation_rms() < 0.4e-3 < result.orientation_rms(result.stages[0].solver.phi)


def test_pose_tool_placement_recovered(robots):
    robot = robots("panda", "panda_link8")
    rng = np.random.default_rng(3)
    truth = perturbed_truth(robot, rng, Perturbation(0.0, 0.0, 0.0))  # nominal geometry: the tool is identifiable
    poses = simulate_pose_campaign(truth, 40, 1e-6, 1e-5, rng)
    result = calibrate(robot, poses, prior=None)
    error = result.tool_placement.inverse() * truth.tool_placement
    assert np.linalg.norm(error.translation) < 1e-5 and np.linalg.norm(error.rotation - np.eye(3)) < 1e-4


def test_prior_block_jacobian(robots):
    robot = robots("ur10", "tool0")
    param = parametrise(robot)
    rng = np.random.default_rng(0)
    phi = param.nominal + rng.normal(0, 1e-3, param.size)
    residual, jacobian = DEFAULT_PRIOR.linearize(param, phi)
    for i in range(param.size):
        step = np.zeros(param.size)
        step[i] = 1e-6
        numeric = -(DEFAULT_PRIOR.compute_error(param, phi + step) - DEFAULT_PRIOR.compute_error(param, phi - step)) / 2e-6
        np.testing.assert_allclose(jacobian[:, i], numeric, atol=1e-6)
    joint = np.array([p.block == "joint" for p in param.parameters])
    assert residual.size == joint.sum()
    assert np.all(DEFAULT_PRIOR.sigmas(param)[~joint] == np.inf)


def test_prior_keeps_weak_directions_near_nominal(robots):
    """Few noisy rows: without a prior some parameters wander far; with it they stay realistic."""
    robot = robots("talos_arm", "gripper_left_base_link")
    rng = np.random.default_rng(5)
    truth = perturbed_truth(robot, rng)
    data = simulate_campaign(truth, 14, 1e-3, rng)
    tight = Prior(1e-3, 2e-3, 20e-3)
    result = calibrate(robot, data, prior=tight)
    joint = [i for i, p in enumerate(result.param.parameters) if p.block == "joint"]
    drift = np.abs(result.phi[joint] - result.param.nominal[joint]) / tight.sigmas(result.param)[joint]
    assert drift.max() < 5.0
    unregularised = calibrate(robot, data, prior=None)
    drift_free = np.abs(unregularised.phi[joint] - unregularised.param.nominal[joint]) / tight.sigmas(result.param)[joint]
    assert drift_free.max() > drift.max()


def test_prior_is_negligible_with_good_data(robots):
    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(2)
    data = simulate_campaign(perturbed_truth(robot, rng), 80, 10e-6, rng)
    with_prior, without = calibrate(robot, data), calibrate(robot, data, prior=None)
    free = without.identifiability.free
    assert np.max(np.abs(with_prior.phi - without.phi)[free] / without.std[free]) < 0.1


def test_cross_validation_partitions_rows(robots):
    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(4)
    truth = perturbed_truth(robot, rng)
    data = simulate_campaign(truth, 50, 20e-6, rng)
    validation = cross_validate(robot, data, folds=5)
    assert sorted(validation.held_out_rows.tolist()) == list(range(50))
    assert validation.errors_calibrated.shape == (50, 3)
    assert validation.rms_calibrated < 60e-6 < 1e-3 < validation.rms_nominal
    single = held_out(robot, data, np.arange(40, 50))
    assert single.folds == 1 and single.errors_calibrated.shape == (10, 3)
    with pytest.raises(DataError, match="folds"):
        cross_validate(robot, data, folds=1)


def test_damped_steps_converge_from_a_bad_start(robots):
    """Errors of 5 mm / 10 mrad per joint origin and 30 mrad offsets, parallel-axis arm."""
    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(8)
    truth = perturbed_truth(robot, rng, Perturbation(5e-3, 10e-3, 30e-3))
    data = simulate_campaign(truth, 100, 10e-6, rng)
    result = calibrate(robot, data, prior=None)
    assert result.converged
    new = robot.random_joint_positions(100, rng, 0.05)
    assert np.sqrt(np.mean(np.sum((result.predict(new) - truth.measure(new)) ** 2, axis=-1))) < 20e-6


def test_poses_and_markers_in_one_problem(robots):
    """A camera's poses and a tracker's marker positions, one fit: both tools and the base recovered."""
    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(0)
    truth = perturbed_truth(robot, rng)
    points = simulate_campaign(truth, 30, 10e-6, rng)
    poses = simulate_pose_campaign(truth, 30, 10e-6, 0.1e-3, rng)
    result = calibrate(robot, [points, poses])
    assert result.param.tool_kind == "mixed" and result.converged
    assert result.identifiability.n_identifiable == 24 + 6 + 3 + 6 - 6  # Everett: a point and a frame share the base
    assert 0.7 < result.noise < 1.3
    new = robot.random_joint_positions(200, rng, 0.05)
    marker_error = np.linalg.norm(result.predict(new) - truth.measure(new), axis=-1)
    assert np.sqrt(np.mean(marker_error**2)) < 20e-6
    frame_error = truth.tool_placement.inverse() * result.tool_placement
    assert np.linalg.norm(frame_error.translation) < 1e-3 and np.linalg.norm(pin.log3(frame_error.rotation)) < 5e-3


def test_two_instruments_of_one_kind(robots):
    robot = robots("panda", "panda_link8")
    rng = np.random.default_rng(9)
    truth = perturbed_truth(robot, rng)
    precise = simulate_campaign(truth, 40, 10e-6, rng)
    coarse = simulate_campaign(truth, 40, 200e-6, rng)
    result = calibrate(robot, [precise, coarse])
    assert isinstance(result.problem.measurements[1], PositionMeasurements)
    assert 0.7 < result.noise < 1.3
    assert result.errors_after.shape == (80, 3)
    assert not isinstance(result.problem.measurements[0], PoseMeasurements)
