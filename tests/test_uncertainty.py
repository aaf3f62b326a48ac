"""The uncertainty report: honest standard deviations, indices, predicted accuracy."""

import numpy as np
import pytest

from pincal.fit.calibration import calibrate
from pincal.fit.prior import DEFAULT_PRIOR
from pincal.campaigns.simulate import perturbed_truth, simulate_campaign
from pincal.fit.uncertainty import ObservabilityIndices, uncertainty


def test_indices_formulas():
    s = np.array([4.0, 2.0, 1.0])
    o = ObservabilityIndices.from_singular_values(s, n_rows=16)
    assert o.o1 == pytest.approx(2.0 / 4.0)
    assert o.o2 == pytest.approx(0.25) and o.o3 == pytest.approx(1.0)
    assert o.o4 == pytest.approx(0.25) and o.o5 == pytest.approx(1.0 / 1.75)
    assert ObservabilityIndices.from_singular_values(np.array([1.0, 0.0]), 4).o1 == 0.0


@pytest.mark.parametrize("prior", [None, DEFAULT_PRIOR], ids=["no prior", "default prior"])
@pytest.mark.parametrize("name, tool", [("ur10", "tool0"), ("panda", "panda_link8"), ("tiago", "arm_tool_link")])
def test_predicted_accuracy_matches_held_out_error(robots, name, tool, prior):
    """Noise estimated from the data (the default): predicted accuracy within 1.5x of the true error."""
    robot = robots(name, tool)
    predicted, actual = [], []
    for seed in range(4):
        rng = np.random.default_rng(100 + seed)
        truth = perturbed_truth(robot, rng)
        result = calibrate(robot, simulate_campaign(truth, 60, 20e-6, rng), prior=prior)
        predicted.append(uncertainty(result).predicted_rms)
        new = robot.random_joint_positions(300, rng, 0.05)
        actual.append(np.sqrt(np.mean(np.sum((result.predict(new) - truth.measure(new)) ** 2, axis=-1))))
    ratio = np.sqrt(np.mean(np.square(actual))) / np.sqrt(np.mean(np.square(predicted)))
    assert 1 / 1.5 < ratio < 1.5, (predicted, actual)


def test_standard_deviations_are_honest(robots):
    """Identifiable parameters fall within 3 reported std of their true values (noise-free fit) in >= 99% of cases."""
    inside, total = 0, 0
    for name, tool in [("ur10", "tool0"), ("panda", "panda_link8"), ("kinova", "j2s6s200_end_effector"),
                       ("xarm7", "link7"), ("z1", "link06")]:
        robot = robots(name, tool)
        for seed in range(20):
            rng = np.random.default_rng(seed)
            truth = perturbed_truth(robot, rng)
            joint_positions = robot.random_joint_positions(60, rng, 0.05)
            exact = simulate_campaign(truth, 60, 0.0, rng)
            exact = type(exact)(joint_positions, truth.measure(joint_positions), 1e-5)
            noisy = type(exact)(joint_positions, truth.measure(joint_positions, 20e-6, rng), 20e-6)
            reference = calibrate(robot, exact, prior=None, noise="known")  # noise-free: nothing to estimate
            result = calibrate(robot, noisy, prior=None)
            free = result.identifiability.free & reference.identifiability.free
            joint = np.array([p.block == "joint" for p in result.param.parameters]) & free
            z = np.abs(result.phi[joint] - reference.phi[joint]) / result.std[joint]
            inside += int(np.sum(z < 3.0))
            total += int(z.size)
    print(f"{inside} of {total} within 3 std")
    assert inside / total >= 0.99, f"{inside} of {total} within 3 std"


def test_correlations_named(robots):
    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(0)
    result = calibrate(robot, simulate_campaign(perturbed_truth(robot, rng), 60, 20e-6, rng))
    report = uncertainty(result)
    names = set(result.param.names)
    assert all(a in names and b in names and abs(c) > 0.95 for a, b, c in report.correlations)
    assert report.condition_number == pytest.approx(result.identifiability.condition_number)


HONESTY_ARMS = [("ur10", "tool0"), ("panda", "panda_link8"), ("kinova", "j2s6s200_end_effector"),
                ("xarm7", "link7"), ("z1", "link06")]


def _within_three_std(result, reference) -> tuple[int, int]:
    """Joint parameters identifiable in both, matched by name."""
    names = [p.name for p, free in zip(result.param.parameters, result.identifiability.free) if free and p.block == "joint"]
    names = [n for n in names if reference.identifiability.free[reference.param.index(n)]]
    mine = np.array([result.param.index(n) for n in names])
    theirs = np.array([reference.param.index(n) for n in names])
    z = np.abs(result.phi[mine] - reference.phi[theirs]) / result.std[mine]
    return int(np.sum(z < 3.0)), int(z.size)


def test_pose_standard_deviations_are_honest(robots):
    from pincal.measurements import PoseMeasurements
    from pincal.campaigns.simulate import simulate_pose_campaign

    inside = total = 0
    for name, tool in HONESTY_ARMS:
        robot = robots(name, tool)
        for seed in range(20):
            rng = np.random.default_rng(seed)
            truth = perturbed_truth(robot, rng)
            noisy = simulate_pose_campaign(truth, 60, 20e-6, 0.2e-3, rng)
            exact = PoseMeasurements(noisy.joint_positions, *truth.measure_poses(noisy.joint_positions),
                                     sigma=noisy.sigma, lever=noisy.lever)
            counts = _within_three_std(calibrate(robot, noisy, prior=None), calibrate(robot, exact, prior=None, noise="known"))
            inside, total = inside + counts[0], total + counts[1]
    print(f"poses: {inside} of {total} within 3 std")
    assert inside / total >= 0.99


def test_table_standard_deviations_are_honest(robots):
    """Plane contacts plus reference holes; the truth's parameters from noise-free positions at many rows."""
    from pincal.campaigns.simulate import simulate_plane_contacts, table_planes

    inside = total = 0
    for name, tool in HONESTY_ARMS:
        robot = robots(name, tool)
        for seed in range(20):
            rng = np.random.default_rng(seed)
            truth = perturbed_truth(robot, rng)
            contacts = simulate_plane_contacts(truth, table_planes(truth, rng), 25, 10e-6, rng)
            holes = simulate_campaign(truth, 6, 10e-6, rng)
            reference = calibrate(robot, simulate_campaign(truth, 150, 0.0, rng), prior=None, noise="known")
            counts = _within_three_std(calibrate(robot, [contacts, holes], prior=None), reference)
            inside, total = inside + counts[0], total + counts[1]
    print(f"table: {inside} of {total} within 3 std")
    assert inside / total >= 0.99


def test_distance_standard_deviations_are_honest(robots):
    from pincal.measurements import DistanceMeasurements

    inside = total = 0
    for name, tool in HONESTY_ARMS:
        robot = robots(name, tool)
        for seed in range(20):
            rng = np.random.default_rng(seed)
            truth = perturbed_truth(robot, rng)
            a, b = (robot.random_joint_positions(80, rng, 0.05) for _ in range(2))
            exact = np.linalg.norm(truth.measure(a)[:, 0] - truth.measure(b)[:, 0], axis=1)
            noisy = DistanceMeasurements(a, b, exact + rng.normal(0, 10e-6, 80), 10e-6)
            reference = calibrate(robot, DistanceMeasurements(a, b, exact, 10e-6), prior=None, noise="known")
            counts = _within_three_std(calibrate(robot, noisy, prior=None), reference)
            inside, total = inside + counts[0], total + counts[1]
    print(f"distances: {inside} of {total} within 3 std")
    assert inside / total >= 0.99
