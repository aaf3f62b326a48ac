"""Compensation: commands that make a (simulated) true robot reach nominal targets and given poses.

The "calibrated" robot here is the simulated truth itself (geometry plus a
first-harmonic joint error per joint), so that what is tested is the
compensation solver: its commands, applied to the true robot through
Pinocchio, must reach the targets to 1e-9 m / 1e-9 rad. An end-to-end test
with a real pincal calibration judges in the measurement frame, where the
calibration is defined.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest

import pincal
from pincal.use.calibrated import CalibratedRobot, ModelFit
from pincal.use.compensation import compensate, solve_pose
from pincal.model.joint_correction import NoCorrection, commands_for
from pincal.campaigns.simulate import perturbed_truth

from conftest import regular_targets

ARMS = [("ur10", "tool0"), ("panda", "panda_link8"), ("kinova", "j2s6s200_end_effector")]


@dataclass(frozen=True, eq=False)
class FirstHarmonic:
    """A synthetic joint error: ``e_j(c) = s_j sin(c_j) + k_j cos(c_j)`` [rad] (encoder eccentricity)."""

    sine: np.ndarray
    cosine: np.ndarray

    def __call__(self, readings: np.ndarray) -> np.ndarray:
        return self.sine * np.sin(readings) + self.cosine * np.cos(readings)

    def as_document(self) -> dict:
        return {"kind": "first-harmonic (test)"}


def true_robot(robots, name: str, tool: str, seed: int = 0) -> CalibratedRobot:
    """A perturbed true robot with a 1 mrad first harmonic per joint, as a CalibratedRobot."""
    robot = robots(name, tool)
    rng = np.random.default_rng(seed)
    truth = perturbed_truth(robot, rng)
    harmonic = FirstHarmonic(rng.normal(0, 1e-3, robot.n_joints), rng.normal(0, 1e-3, robot.n_joints))
    fit = ModelFit(truth.base, truth.tool_points)
    offsets = np.array([truth.offsets[j.name] for j in robot.chain])
    return CalibratedRobot(robot, tuple(truth.joint_placements()), offsets, harmonic, fit, fit)


def true_tool_poses(calibrated: CalibratedRobot, commands: np.ndarray) -> np.ndarray:
    """Tool frame of the true robot at ``commands``, computed here from Pinocchio directly."""
    robot = calibrated.robot
    model = pin.Model(robot.chain_model)
    for joint, placement in zip(robot.chain, calibrated.joint_placements):
        model.jointPlacements[joint.index] = placement
    data = model.createData()
    angles = commands + calibrated.correction(commands)
    out = []
    for q in robot.configuration(angles):
        pin.framesForwardKinematics(model, data, q)
        out.append(data.oMf[robot.tool_frame_id].homogeneous.copy())
    return np.array(out)


def nominal_tool_poses(robot, joint_positions: np.ndarray) -> np.ndarray:
    data = robot.chain_model.createData()
    out = []
    for q in robot.configuration(joint_positions):
        pin.framesForwardKinematics(robot.chain_model, data, q)
        out.append(data.oMf[robot.tool_frame_id].homogeneous.copy())
    return np.array(out)


def pose_differences(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position [m] and orientation [rad] differences of two sets of placements."""
    position = np.linalg.norm(a[:, :3, 3] - b[:, :3, 3], axis=1)
    orientation = np.array([np.linalg.norm(pin.log3(x[:3, :3].T @ y[:3, :3])) for x, y in zip(a, b)])
    return position, orientation


@pytest.mark.parametrize("name, tool", ARMS, ids=[a for a, _ in ARMS])
def test_compensated_joint_targets_put_the_true_tool_on_the_nominal_target(robots, name, tool):
    calibrated = true_robot(robots, name, tool)
    targets = regular_targets(calibrated.robot, 1000, np.random.default_rng(1))
    result = compensate(calibrated, targets)
    assert result.reached.all(), [r for r in result.reasons if r][:3]
    position, orientation = pose_differences(true_tool_poses(calibrated, result.commands),
                                             nominal_tool_poses(calibrated.robot, targets))
    assert position.max() < 1e-9 and orientation.max() < 1e-9  # acceptance: 1 um
    assert np.median(result.uncompensated_position) > 1e-3  # millimetres uncompensated
    uncompensated, _ = pose_differences(true_tool_poses(calibrated, targets),
                                        nominal_tool_poses(calibrated.robot, targets))
    np.testing.assert_allclose(result.uncompensated_position, uncompensated, rtol=1e-9)
    np.testing.assert_allclose(result.corrections, result.commands - targets)
    assert result.residual_position.max() <= 1e-9 and result.residual_orientation.max() <= 1e-9


@pytest.mark.parametrize("name, tool", ARMS, ids=[a for a, _ in ARMS])
def test_pose_targets_are_reached_nearest_to_the_seed(robots, name, tool):
    calibrated = true_robot(robots, name, tool, seed=2)
    rng = np.random.default_rng(3)
    configurations = regular_targets(calibrated.robot, 200, rng)
    poses = true_tool_poses(calibrated, configurations)
    seeds = configurations + rng.normal(0, 0.02, configurations.shape)
    result = solve_pose(calibrated, poses, seeds)
    assert result.reached.all(), [r for r in result.reasons if r][:3]
    position, orientation = pose_differences(true_tool_poses(calibrated, result.commands), poses)
    assert position.max() < 1e-9 and orientation.max() < 1e-9
    if calibrated.robot.n_joints == 6:  # a unique solution near the seed: the configuration the pose came from
        np.testing.assert_allclose(result.commands, configurations, atol=1e-7)
    else:  # redundant: nearest to the seed, so command - seed is normal to the self-motion
        assert _null_space_part(calibrated, result.commands, seeds).max() < 1e-7
    # the nominal model's own solution for the same pose is what the correction is measured from
    nominal_position, _ = pose_differences(nominal_tool_poses(calibrated.robot, result.references), poses)
    assert nominal_position.max() < 1e-9


def _null_space_part(calibrated: CalibratedRobot, commands: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """|part of (command - seed) along the self-motion|, in model angles, per row."""
    robot = calibrated.robot
    model = calibrated.chain_model()
    data = model.createData()
    angles, seed_angles = calibrated.model_angles(commands), calibrated.model_angles(seeds)
    out = []
    for q, a, s in zip(robot.configuration(angles), angles, seed_angles):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        jacobian = pin.getFrameJacobian(model, data, robot.tool_frame_id, pin.LOCAL_WORLD_ALIGNED)
        projector = np.eye(robot.n_joints) - np.linalg.pinv(jacobian) @ jacobian
        out.append(np.linalg.norm(projector @ (a - s)))
    return np.array(out)


def test_pose_targets_in_the_measurement_frame_and_along_a_path(robots):
    calibrated = true_robot(robots, "ur10", "tool0", seed=4)
    path = np.linspace(0.0, 1.0, 50)[:, None] * np.array([0.8, 0.5, -0.6, 0.7, 0.4, 1.0]) + np.array(
        [0.1, -1.2, 1.4, -1.5, 1.2, 0.3])
    poses = true_tool_poses(calibrated, path)
    in_measurement = calibrated.calibrated.base_placement.homogeneous @ poses
    result = solve_pose(calibrated, in_measurement, path[0] + 0.01, frame="measurement", continuity=True)
    assert result.reached.all()
    np.testing.assert_allclose(result.commands, path, atol=1e-7)
    with pytest.raises(ValueError, match="frame"):
        solve_pose(calibrated, poses, path[0], frame="tool")


def test_unreachable_and_out_of_limit_rows_are_named_and_the_rest_still_come_out(robots):
    calibrated = true_robot(robots, "kinova", "j2s6s200_end_effector", seed=5)
    robot = calibrated.robot
    targets = regular_targets(robot, 4, np.random.default_rng(6))
    second = [j.name for j in robot.chain].index("j2s6s200_joint_2")
    outside = targets[1].copy()
    outside[second] = robot.chain[second].lower - 0.02  # below the joint's lower limit
    joint_result = compensate(calibrated, np.vstack([targets[:1], outside[None], targets[2:]]))
    assert joint_result.reached.tolist() == [True, False, True, True]
    assert joint_result.reasons[1].startswith("joint target outside the joint limits: 'j2s6s200_joint_2'")
    assert np.isnan(joint_result.commands[1]).all() and np.isfinite(joint_result.commands[[0, 2, 3]]).all()

    poses = true_tool_poses(calibrated, np.vstack([targets[:2], outside[None]]))
    poses[1, :3, 3] += [5.0, 0.0, 0.0]  # 5 m further than the arm reaches
    pose_result = solve_pose(calibrated, poses, np.vstack([targets[:2], outside[None]]))
    assert pose_result.reached.tolist() == [True, False, False]
    assert pose_result.reasons[1].startswith("out of reach: the closest pose found is")
    assert pose_result.reasons[2].startswith("the command is outside the joint limits: 'j2s6s200_joint_2'")


def test_commands_for_inverts_the_joint_correction():
    rng = np.random.default_rng(7)
    harmonic = FirstHarmonic(rng.normal(0, 2e-3, 6), rng.normal(0, 2e-3, 6))
    angles = rng.uniform(-3, 3, (100, 6))
    solution = commands_for(harmonic, angles)
    assert solution.converged.all()
    np.testing.assert_allclose(solution.commands + harmonic(solution.commands), angles, atol=1e-13, rtol=0)
    np.testing.assert_array_equal(commands_for(NoCorrection(), angles).commands, angles)
    runaway = FirstHarmonic(np.full(6, 2.0), np.zeros(6))  # |de/dc| up to 2: no contraction
    assert not commands_for(runaway, angles).converged.all()


def test_a_correction_that_does_not_converge_is_a_reason(robots):
    calibrated = true_robot(robots, "ur10", "tool0")
    runaway = CalibratedRobot(calibrated.robot, calibrated.joint_placements, calibrated.encoder_offsets,
                              FirstHarmonic(np.full(6, 1.5), np.zeros(6)), calibrated.calibrated, calibrated.nominal)
    result = compensate(runaway, regular_targets(calibrated.robot, 3, np.random.default_rng(8)))
    assert not result.reached.any()
    assert all(r.startswith("the joint correction does not converge (|c + e(c) - theta| =") for r in result.reasons)


def _targets_as_measured(result, robot, targets):
    """(N, 3) where the tracker should see the marker at the nominal targets: the calibrated base places them."""
    nominal = nominal_tool_poses(robot, targets)
    return (nominal[:, :3, :3] @ result.tool_points[0] + nominal[:, :3, 3]) @ result.base_placement.rotation.T \
        + result.base_placement.translation


def test_calibration_result_compensates_the_measured_robot(robots):
    """End to end: a noise-free campaign, pincal's calibration, compensation judged by the instrument."""
    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(9)
    truth = perturbed_truth(robot, rng)
    result = pincal.calibrate(robot, pincal.simulate_campaign(truth, 60, 0.0, rng), prior=None)
    targets = regular_targets(robot, 300, rng)
    compensation = result.compensate(targets)
    assert compensation.reached.all()
    wanted = _targets_as_measured(result, robot, targets)
    measured = truth.measure(compensation.commands)[:, 0]
    assert np.linalg.norm(measured - wanted, axis=1).max() < 1e-9
    assert np.median(np.linalg.norm(truth.measure(targets)[:, 0] - wanted, axis=1)) > 1e-3
    poses = result.calibrated_robot().tool_poses(targets[:20])
    np.testing.assert_allclose(result.solve_pose(poses, targets[:20] + 0.01).commands, targets[:20], atol=1e-7)


def test_a_calibrated_harmonic_model_compensates_the_measured_robot(robots):
    """End to end with joint errors: a truth with first harmonics, pincal's harmonic calibration, compensation."""
    from pincal.model.joint_errors import Harmonic
    from pincal.campaigns.simulate import Perturbation

    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(10)
    truth = perturbed_truth(robot, rng, Perturbation(harmonic=1e-3))
    result = pincal.calibrate(robot, pincal.simulate_campaign(truth, 60, 0.0, rng), prior=None,
                              joint_errors=(Harmonic(),))
    assert result.calibrated_robot().correction is not None and result.joint_errors is not None
    targets = regular_targets(robot, 200, rng)
    compensation = result.compensate(targets)
    assert compensation.reached.all()
    wanted = _targets_as_measured(result, robot, targets)
    measured = truth.measure(compensation.commands)[:, 0]
    assert np.linalg.norm(measured - wanted, axis=1).max() < 1e-8
    geometric = pincal.calibrate(robot, pincal.simulate_campaign(truth, 60, 0.0, rng), prior=None).compensate(targets)
    assert np.median(np.linalg.norm(truth.measure(geometric.commands)[:, 0] - wanted, axis=1)) > 1e-5
