"""What the data cannot pin down at its noise level: named with the reason, left to the prior or held."""

import os
import re

import numpy as np
import pinocchio as pin
import pytest

from pincal.fit.calibration import calibrate
from pincal.measurements import PositionMeasurements
from pincal.model.robot import load_robot
from pincal.campaigns.simulate import perturbed_truth


def _with_joint_fixed(robot, name: str, angle: float, directory) -> str:
    """The robot's URDF with joint ``name`` made fixed at ``angle`` (folded into its origin)."""
    text = robot.urdf_path.read_text()
    start = text.index(f'name="{name}"')
    end = text.index("</joint>", start)
    block = text[start:end]
    rpy = re.search(r'rpy="([^"]*)"', block)
    xyz = re.search(r'xyz="([^"]*)"', block).group(1)
    axis = np.array([float(v) for v in re.search(r'<axis xyz="([^"]*)"', block).group(1).split()])
    origin = pin.SE3(pin.rpy.rpyToMatrix(*[float(v) for v in rpy.group(1).split()]), np.array([float(v) for v in xyz.split()]))
    folded = pin.rpy.matrixToRpy((origin * pin.SE3(pin.exp3(axis * angle), np.zeros(3))).rotation)
    block = block.replace('type="revolute"', 'type="fixed"').replace(rpy.group(0), 'rpy="%r %r %r"' % tuple(map(float, folded)))
    path = os.path.join(directory, "fixed.urdf")
    with open(path, "w") as f:
        f.write(text[:start] + block + text[end:])
    return path


def _held_out_error(result, joint_positions, truth_points) -> float:
    errors = PositionMeasurements(joint_positions, truth_points, 1.0).position_errors(result.param, result.phi)
    return float(np.sqrt(np.mean(np.sum(errors**2, axis=1))))


@pytest.mark.parametrize("held", [0, 3])
def test_a_joint_that_does_not_move_is_named_and_the_fit_still_predicts(robots, tmp_path, held):
    """Panda with one joint within 1e-4 rad: converged in at most 30 iterations, that joint named, held-out
    configurations (the joint still) predicted as well as by a fit of a URDF with that joint fixed."""
    robot = robots("panda", "panda_link8")
    rng = np.random.default_rng(0)
    truth = perturbed_truth(robot, rng)
    q = robot.random_joint_positions(160, rng, 0.05)
    q[:, held] = 0.3 + rng.uniform(-5e-5, 5e-5, len(q))
    points = truth.measure(q, 20e-6, rng)
    result = calibrate(robot, PositionMeasurements(q[:60], points[:60]))
    assert result.converged and result.iterations <= 30
    name = robot.chain[held].name
    weak = result.identifiability.weak
    assert sum(w.reason.startswith(f"{name} moves only") for w in weak) >= 2, weak
    assert all(name in w.reason for w in weak), weak
    assert not {w.name for w in weak} & set(result.identifiability.identifiable_names)

    fixed = load_robot(_with_joint_fixed(robot, name, 0.3, tmp_path), "panda_link8")
    others = [k for k in range(len(robot.chain)) if k != held]
    reference = calibrate(fixed, PositionMeasurements(q[:60, others], points[:60]))
    exact = truth.measure(q[60:])
    error = _held_out_error(result, q[60:], exact)
    assert error < 40e-6 and error < 1.2 * _held_out_error(reference, q[60:, others], exact)


def test_without_a_prior_weak_parameters_are_held_at_nominal(robots):
    robot = robots("panda", "panda_link8")
    rng = np.random.default_rng(1)
    truth = perturbed_truth(robot, rng)
    q = robot.random_joint_positions(60, rng, 0.05)
    q[:, 0] = 0.1 + rng.uniform(-5e-5, 5e-5, len(q))
    result = calibrate(robot, PositionMeasurements(q, truth.measure(q, 20e-6, rng)), prior=None)
    assert result.converged and result.identifiability.weak
    for weak in result.identifiability.weak:
        i = result.param.index(weak.name)
        assert not result.identifiability.free[i] and result.phi[i] == result.param.nominal[i]


def test_well_spread_data_has_no_weak_parameter(robots):
    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(2)
    truth = perturbed_truth(robot, rng)
    q = robot.random_joint_positions(60, rng, 0.05)
    result = calibrate(robot, PositionMeasurements(q, truth.measure(q, 20e-6, rng)))
    assert result.identifiability.weak == () and result.identifiability.n_identifiable == 27
