"""The new measurement kinds and sessions: analytic Jacobians against central differences, and their algebra."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_se3
from jacobian_check import central_differences, mismatched_columns

from pincal.fit.sessions import bind, campaign_parametrisation
from pincal.measurements import BallBar, FixedPoints, PointDistance, PoseMeasurements, PositionMeasurements
from pincal.model.parametrisation import parametrise
from pincal.model.scale import scale_direction, scaled

ARMS = [("ur10", "tool0"), ("panda", "panda_link8"), ("tiago", "arm_tool_link")]


def assert_jacobian(model, param, phi, model_rtol=0.0):
    """The analytic Jacobian against central differences (``model_rtol``: a stated approximation of it)."""
    residual, jacobian = model.linearize(param, phi)
    np.testing.assert_allclose(residual, model.compute_error(param, phi), rtol=0, atol=1e-9)
    bad = mismatched_columns(jacobian, central_differences(model, param, phi), param.names, model_rtol)
    assert not bad, bad
    return jacobian


def generic_phi(param, rng):
    phi = param.nominal.copy()
    for block in param.joint_slices:
        phi[block] += rng.normal(0.0, 1e-2, block.stop - block.start)
    phi = param.with_base_and_tool(phi, random_se3(rng), rng.uniform(-0.1, 0.1, (param.n_markers, 3)))
    for k in range(param.n_frames):
        phi = param.with_frame(phi, random_se3(rng, 0.1), k)
    phi[param.point_slice] = rng.uniform(-1.0, 1.0, param.point_slice.stop - param.point_slice.start)
    return phi


@pytest.mark.parametrize("name, tool", ARMS)
def test_fixed_point_ball_bar_and_known_distance_jacobians(robots, name, tool):
    robot = robots(name, tool)
    rng = np.random.default_rng(2)
    q = robot.random_joint_positions(8, rng)
    names = ("A", "B", "A", "C", "B", "C", "A", "B")
    param = parametrise(robot, 2, "points", (), 0, ("A", "B", "C"))
    phi = generic_phi(param, rng)
    for model in (FixedPoints(q, names, 2e-5, marker=1), BallBar(q, names, rng.uniform(0.2, 0.8, 8), 1e-5),
                  PointDistance("A", "C", 0.3, 1e-6)):
        jacobian = assert_jacobian(model, param, phi)
        moved = np.abs(jacobian).max(axis=0)[param.point_slice].reshape(3, 3).max(axis=1) > 0
        assert moved.tolist() == ([True, False, True] if isinstance(model, PointDistance) else [True] * 3)


def test_fixed_point_residual_is_blind_to_the_fixture_frame(robots):
    """Moving the fixture frame and its points together changes no residual: an exact null direction."""
    robot = robots("panda", "panda_link8")
    rng = np.random.default_rng(3)
    param = parametrise(robot, 1, "points", (), 0, ("A", "B"))
    phi = generic_phi(param, rng)
    model = FixedPoints(robot.random_joint_positions(10, rng), ("A", "B") * 5, 1e-5)
    g = random_se3(rng)
    moved = param.with_base_and_tool(phi, g * param.base_placement(phi), param.tool_points(phi))
    for k in range(2):
        start = param.point_slice.start + 3 * k
        moved[start : start + 3] = g.act(param.point(phi, k))
    np.testing.assert_allclose(model.compute_error(param, moved), model.compute_error(param, phi), atol=1e-8)


def test_several_measured_frames_jacobian_with_unseen_frames(robots):
    robot = robots("panda", "panda_link8")
    rng = np.random.default_rng(5)
    param = parametrise(robot, 0, "pose", frame=2)
    assert param.n_frames == 2 and param.names[-6:] == tuple(f"tool2.{k}" for k in ("x", "y", "z", "rx", "ry", "rz"))
    phi = generic_phi(param, rng)
    q = robot.random_joint_positions(10, rng)
    blank = PoseMeasurements(q, np.zeros((10, 2, 3)), np.tile(np.eye(3), (10, 2, 1, 1)), 1.0)
    positions, rotations = blank.predict(param, phi)
    turned = np.einsum("nkij,njl->nkil", rotations, np.array([pin.exp3(rng.normal(0, 1e-8, 3)) for _ in range(10)]))
    positions = positions + rng.normal(0, 1e-3, positions.shape)
    positions[2, 1] = positions[5, 0] = np.nan  # frame 2 unseen in row 2, frame 1 in row 5
    model = PoseMeasurements(q, positions, turned, 2e-4, 0.2)
    assert model.n_residuals == 6 * 18 and model.group_rows().tolist().count(2) == 1
    assert_jacobian(model, param, phi, model_rtol=1e-7)  # log3's derivative as the identity, at 1e-8 rad


def _sessions(robot, rng, remounted):
    models = []
    for name in ("day1", "day2"):
        q = robot.random_joint_positions(6, rng)
        models.append(PositionMeasurements(q, rng.normal(size=(6, 2, 3)), 1e-5, session=name))
    models.append(FixedPoints(robot.random_joint_positions(6, rng), ("A", "B") * 3, 1e-5, session="fixture"))
    return models


@pytest.mark.parametrize("remounted", [False, True])
def test_session_jacobians_scatter_into_the_whole_vector(robots, remounted):
    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(7)
    models = _sessions(robot, rng, remounted)
    param = campaign_parametrisation(robot, models, remounted)
    owned = [p.name for p in param.parameters if p.session == "day2"]
    assert owned[:6] == [f"session.day2.base.{k}" for k in ("x", "y", "z", "rx", "ry", "rz")]
    assert ("session.day2.marker2.z" in owned) is remounted
    assert ("marker2.z" in param.names) is not remounted
    phi = param.nominal + rng.normal(0, 1e-2, param.size)
    for model in bind(param, models):
        jacobian = assert_jacobian(model, param, phi)
        others = [i for i, p in enumerate(param.parameters) if p.session not in (None, model.session)]
        assert not jacobian[:, others].any()  # no other session's blocks


def test_session_scale_direction_is_the_derivative_of_scaling(robots):
    robot = robots("panda", "panda_link8")
    rng = np.random.default_rng(8)
    param = campaign_parametrisation(robot, _sessions(robot, rng, True), True)
    phi = param.nominal + rng.normal(0, 1e-2, param.size)
    numeric = (scaled(param, phi, 1 + 1e-7) - scaled(param, phi, 1 - 1e-7)) / 2e-7
    base = [i for i, p in enumerate(param.parameters) if p.block == "base" and p.unit == "rad"]
    keep = np.setdiff1d(np.arange(param.size), base)  # base rotations do not scale
    direction = scale_direction(param, phi)
    # base translations: the direction is in the local step (root frame), the difference in the stored vector
    for _, session in ((s.name, s) for s in param.sessions):
        t = session.indices[session.param.base_slice][:3]
        rotation = session.param.base_placement(session.local(phi)).rotation
        direction[t] = rotation @ direction[t]
    np.testing.assert_allclose(direction[keep], numeric[keep], atol=1e-6)


def test_reach_seats_the_tool_point_and_its_jacobian(robots):
    from pincal.model.reach import reach, tool_point_and_jacobian

    for name, tool in (("tiago", "arm_tool_link"), ("kinova", "j2s6s200_end_effector")):
        robot = robots(name, tool)
        model, data = robot.chain_model, robot.chain_model.createData()
        rng = np.random.default_rng(9)
        q = robot.random_joint_positions(1, rng, 0.2)[0]
        point = np.array([0.03, -0.02, 0.1])
        x, jacobian = tool_point_and_jacobian(robot, model, data, q, point)
        numeric = np.column_stack([
            (tool_point_and_jacobian(robot, model, data, q + d, point)[0]
             - tool_point_and_jacobian(robot, model, data, q - d, point)[0]) / 2e-6
            for d in np.eye(len(q)) * 1e-6
        ])
        np.testing.assert_allclose(jacobian, numeric, atol=1e-8)
        for _ in range(10):
            seated = reach(robot, model, point, x, robot.random_joint_positions(1, rng, 0.05)[0])
            if seated is not None:
                break
        assert seated is not None
        assert np.linalg.norm(tool_point_and_jacobian(robot, model, data, seated, point)[0] - x) < 1e-9
        lower, upper = np.array([j.lower for j in robot.chain]), np.array([j.upper for j in robot.chain])
        assert np.all((seated >= lower) & (seated <= upper))


@pytest.mark.parametrize("name, tool", ARMS)
def test_the_arm_turn_is_a_symmetry_at_any_geometry(robots, name, tool):
    """The arm turned about its first fixed axis (tiago: about its torso's slide) with the frame turned back:
    no pose moves, at a perturbed geometry too; fixed points' residual vectors only turn."""
    from pincal.fit.gauge import first_axis_turn

    robot = robots(name, tool)
    rng = np.random.default_rng(10)
    param = parametrise(robot, 1, "points", (), 1, ("A",))
    phi = generic_phi(param, rng)
    turn = first_axis_turn(param, np.ones(param.size, bool))
    q = robot.random_joint_positions(20, rng)
    _, jacobian = PoseMeasurements(q, np.zeros((20, 3)), np.tile(np.eye(3), (20, 1, 1)), 1.0).linearize(param, phi)
    assert np.abs(jacobian @ turn).max() < 1e-12 * np.abs(jacobian).max()
    fixed = FixedPoints(q, ("A",) * 20, 1.0)
    residual, jacobian = fixed.linearize(param, phi)
    image = (jacobian @ turn).reshape(-1, 3)
    np.testing.assert_allclose(np.einsum("ni,ni->n", image, residual.reshape(-1, 3)), 0.0, atol=1e-9)
    assert first_axis_turn(param, np.array([p.block != "base" for p in param.parameters])) is None


def test_pose_orientation_errors_are_pinocchio_log3_row_by_row():
    """The pose residual's vectorised log3 is Pinocchio's, from tiny angles through pi."""
    from pincal.transforms import log3_rows

    rng = np.random.default_rng(5)
    axes = rng.normal(size=(400, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate([10.0 ** rng.uniform(-12, -3, 100), rng.uniform(0, np.pi, 200), np.pi - 10.0 ** rng.uniform(-9, -1, 100)])
    rotations = np.array([pin.exp3(a * w) for a, w in zip(angles, axes)])
    expected = np.array([pin.log3(r) for r in rotations])
    np.testing.assert_allclose(log3_rows(rotations), expected, rtol=0, atol=1e-12)
