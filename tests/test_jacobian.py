"""Tests for PositionMeasurements.linearize: the analytic Jacobian against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import ARM_IDS, ARMS, random_se3
from jacobian_check import central_differences, jacobian_mismatch, mismatched_columns
from pincal.measurements import PositionMeasurements
from pincal.model.parametrisation import parametrise

N_MARKERS = 2
N_ROWS = 12
STEP = 1e-6


def _random_problem(robot, seed: int, sigma: float = 1.0):
    """A parametrisation, a generic (non-nominal) phi and measurements around it."""
    rng = np.random.default_rng(seed)
    param = parametrise(robot, N_MARKERS)
    phi = param.nominal.copy()
    for block in param.joint_slices:
        phi[block] += rng.normal(0.0, 1e-2, block.stop - block.start)
    phi = param.with_base_and_tool(phi, random_se3(rng), rng.uniform(-0.1, 0.1, (N_MARKERS, 3)))
    readings = robot.random_joint_positions(N_ROWS, rng)
    blank = PositionMeasurements(readings, np.zeros((N_ROWS, N_MARKERS, 3)), sigma)
    points = blank.predict(param, phi) + rng.normal(0.0, 1e-3, (N_ROWS, N_MARKERS, 3))
    return param, phi, PositionMeasurements(readings, points, sigma), rng


@pytest.mark.parametrize("name, tool", ARMS, ids=ARM_IDS)
def test_jacobian_matches_finite_differences(robots, name, tool):
    robot = robots(name, tool)
    param, phi, measurements, _ = _random_problem(robot, seed=7)
    residual, jacobian = measurements.linearize(param, phi)
    assert jacobian.shape == (3 * N_ROWS * N_MARKERS, param.size)
    np.testing.assert_allclose(residual, measurements.compute_error(param, phi), rtol=0, atol=1e-12)

    check = central_differences(measurements, param, phi)
    bad = mismatched_columns(jacobian, check, param.names)
    assert not bad, f"{name}: Jacobian columns off (miss / allowed): {bad}"
    # Every column moves something (a generic phi, two markers, many rows).
    assert np.all(np.abs(check.numeric).max(axis=0) > 1e-6)


def test_jacobian_check_can_fail(robots):
    """The comparison catches a wrong retraction convention (left base step)."""
    import pinocchio as pin

    robot = robots("ur10", "tool0")
    param, phi, measurements, _ = _random_problem(robot, seed=3)
    _, jacobian = measurements.linearize(param, phi)
    b = param.base_slice
    errors = []
    for i in range(b.start + 3, b.stop):
        delta = np.zeros(6)
        delta[i - b.start] = STEP
        values = []
        for sign in (1.0, -1.0):
            base = pin.exp6(pin.Motion(sign * delta)) * param.base_placement(phi)  # world step
            shifted = param.with_base_and_tool(phi, base, param.tool_points(phi))
            values.append(measurements.compute_error(param, shifted))
        column = -(values[0] - values[1]) / (2 * STEP)
        errors.append(np.abs(column - jacobian[:, i]).max() / max(np.abs(jacobian[:, i]).max(), 1e-3))
    assert max(errors) > 1e-2


@pytest.mark.parametrize("sigma", [1.0, 2e-5])
def test_jacobian_is_weighted_by_sigma(robots, sigma):
    robot = robots("panda", "panda_link8")
    param, phi, unit, _ = _random_problem(robot, seed=11, sigma=1.0)
    weighted = PositionMeasurements(unit.joint_positions, unit.points, sigma)
    r1, j1 = unit.linearize(param, phi)
    r2, j2 = weighted.linearize(param, phi)
    np.testing.assert_allclose(r2 * sigma, r1, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(j2 * sigma, j1, rtol=1e-12, atol=1e-15)
    # Residual is measured - predicted, divided by sigma.
    expected = (unit.points - unit.predict(param, phi)).reshape(-1) / sigma
    np.testing.assert_allclose(r2, expected, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("name, tool", [ARMS[0], ARMS[5]], ids=[ARM_IDS[0], ARM_IDS[5]])
def test_missing_markers_drop_rows(robots, name, tool):
    robot = robots(name, tool)
    param, phi, full, rng = _random_problem(robot, seed=5)
    points = full.points.copy()
    hidden = rng.random((N_ROWS, N_MARKERS)) < 0.3
    hidden[0] = True  # a row with no marker at all
    hidden[1] = [False, True]
    hidden[2] = [True, False]
    hidden[3] = False
    points[hidden] = np.nan
    points[4, 0, 1] = np.nan  # one NaN coordinate hides the whole marker
    seen = ~hidden
    seen[4, 0] = False
    partial = PositionMeasurements(full.joint_positions, points, full.sigma)

    np.testing.assert_array_equal(partial.seen, seen)
    assert partial.n_residuals == 3 * seen.sum()

    r_full, j_full = full.linearize(param, phi)
    r_part, j_part = partial.linearize(param, phi)
    assert r_part.shape == (3 * seen.sum(),)
    assert j_part.shape == (3 * seen.sum(), param.size)
    assert np.all(np.isfinite(r_part)) and np.all(np.isfinite(j_part))

    keep = np.repeat(seen.reshape(-1), 3)  # row-major (row, marker, xyz), as in the full vector
    np.testing.assert_allclose(r_part, r_full[keep], rtol=0, atol=1e-12)
    np.testing.assert_allclose(j_part, j_full[keep], rtol=0, atol=1e-12)
    e_part = partial.compute_error(param, phi)
    np.testing.assert_allclose(e_part, r_part, rtol=0, atol=1e-12)

    # The finite-difference Jacobian of the partial residual is the kept rows.
    assert not mismatched_columns(j_part, central_differences(partial, param, phi), param.names)


def test_prismatic_arm_setup(prismatic_arm):
    """The probe arm has the link forms the next test relies on."""
    param = parametrise(prismatic_arm, N_MARKERS)
    assert [link.form for link in param.links] == ["root", "dh", "dh", "hayati", "dh"]
    assert "j3.theta" in param.names and "j5.theta" in param.names  # after a prismatic joint


def test_prismatic_arm_columns_other_than_prismatic_link_rotations(prismatic_arm):
    """Everything except the alpha / beta of a prismatic joint's link is right on the probe arm."""
    param, phi, measurements, _ = _random_problem(prismatic_arm, seed=7)
    bad = jacobian_mismatch(measurements, param, phi)
    assert not set(bad) - {"j2.alpha", "j4.alpha", "j4.beta"}, bad


def test_prismatic_arm_jacobian_matches_finite_differences(prismatic_arm):
    param, phi, measurements, _ = _random_problem(prismatic_arm, seed=7)
    bad = jacobian_mismatch(measurements, param, phi)
    assert not bad, bad


@pytest.mark.parametrize("name, tool", [ARMS[0], ARMS[1], ARMS[5]], ids=[ARM_IDS[0], ARM_IDS[1], ARM_IDS[5]])
def test_pose_jacobian_matches_finite_differences(robots, name, tool):
    """Pose rows: position and lever-weighted orientation columns, base and measured frame on SE(3).

    The orientation columns take the derivative of log3 as the identity, exact
    where the orientation error vanishes (Gauss-Newton's first-order model of
    it elsewhere): the measured orientations are the predicted ones here.
    """
    import pinocchio as pin

    from pincal.measurements import PoseMeasurements

    robot = robots(name, tool)
    rng = np.random.default_rng(5)
    param = parametrise(robot, 0, "pose")
    phi = param.nominal.copy()
    for block in param.joint_slices:
        phi[block] += rng.normal(0.0, 1e-2, block.stop - block.start)
    phi = param.with_base_and_tool(phi, random_se3(rng), random_se3(rng))
    readings = robot.random_joint_positions(N_ROWS, rng)
    blank = PoseMeasurements(readings, np.zeros((N_ROWS, 3)), np.tile(np.eye(3), (N_ROWS, 1, 1)), 2e-4, 0.2)
    positions, rotations = blank.predict(param, phi)
    turned = np.array([r @ pin.exp3(rng.normal(0.0, 1e-8, 3)) for r in rotations])
    measurements = PoseMeasurements(readings, positions + rng.normal(0.0, 1e-3, positions.shape), turned, 2e-4, 0.2)

    residual, jacobian = measurements.linearize(param, phi)
    assert jacobian.shape == (6 * N_ROWS, param.size)
    np.testing.assert_allclose(residual, measurements.compute_error(param, phi), rtol=0, atol=1e-9)
    check = central_differences(measurements, param, phi)
    # log3's derivative taken as the identity: off by about the orientation error (1e-8 rad here) in relative terms.
    assert not mismatched_columns(jacobian, check, param.names, model_rtol=1e-7)
    assert np.all(np.abs(check.numeric).max(axis=0) > 1e-6)
