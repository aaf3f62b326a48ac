"""Joint errors in every kind of measurement and across sessions: analytic columns and recovery."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import random_se3, rms
from jacobian_check import jacobian_mismatch
from test_joint_errors import weight_steps  # each weight stepped in its own scale
from pincal.fit.calibration import calibrate
from pincal.campaigns.kinds import session_truths, simulate_sessions
from pincal.model.joint_errors import Compliance, Harmonic, Payload
from pincal.measurements import (
    BallBar, DistanceMeasurements, FixedPoints, PlaneContacts, PoseMeasurements, PositionMeasurements,
)
from pincal.model.parametrisation import parametrise
from pincal.fit.sessions import bind, campaign_parametrisation
from pincal.campaigns.simulate import Perturbation, perturbed_truth

MODELS = (Harmonic(2), Compliance(Payload(2.0, (0.01, -0.02, 0.05))))


def _assert_jacobian(model, param, phi):
    residual, jacobian = model.linearize(param, phi)
    np.testing.assert_allclose(residual, model.compute_error(param, phi), rtol=0, atol=1e-9)
    # Zero columns (a distance sees no base) are judged by the round-off of residuals weighted by 1/sigma.
    bad = jacobian_mismatch(model, param, phi, weight_steps(param))
    assert not bad, bad
    moved = np.abs(jacobian[:, param.error_slice]).max(axis=0)
    assert np.all(moved > 0), [n for n, m in zip(param.names[param.error_slice], moved) if not m > 0]


def _weights(param, phi, rng):
    phi = phi.copy()
    for block in param.joint_slices:
        phi[block] += rng.normal(0.0, 1e-2, block.stop - block.start)
    phi[param.error_slice] = [rng.normal(0.0, 1e-3) / t.scale for t in param.error_terms]
    return phi


@pytest.mark.parametrize("name, tool", [("ur10", "tool0"), ("panda", "panda_link8")])
def test_every_kind_s_joint_error_columns_match_central_differences(robots, name, tool):
    robot = robots(name, tool)
    rng = np.random.default_rng(5)
    q = robot.random_joint_positions(6, rng)
    names = ("A", "B", "A", "B", "A", "B")
    param = parametrise(robot, 1, "points", ("table",), 2, ("A", "B"), joint_errors=MODELS)
    phi = param.with_base_and_tool(param.nominal, random_se3(rng), rng.uniform(-0.1, 0.1, (1, 3)))
    for k in range(2):
        phi = param.with_frame(phi, random_se3(rng, 0.1), k)
    phi[param.point_slice] = rng.uniform(-1.0, 1.0, 6)
    phi = _weights(param, phi, rng)
    blank = PoseMeasurements(q, np.zeros((6, 2, 3)), np.tile(np.eye(3), (6, 2, 1, 1)), 1e-4, 0.2)
    positions, rotations = blank.predict(param, phi)  # measured near the prediction: the small-error rotation rates hold
    frames = PoseMeasurements(q, positions + rng.normal(0, 1e-3, positions.shape), rotations, 1e-4, 0.2)
    for model in (FixedPoints(q, names, 2e-5), BallBar(q, names, rng.uniform(0.2, 0.8, 6), 1e-5),
                  PlaneContacts(q, ("table",) * 6, 1e-5), frames,
                  DistanceMeasurements(q[:3], q[3:], np.full(3, 0.4), 1e-5)):
        _assert_jacobian(model, param, phi)


def test_session_views_share_the_one_block_of_weights(robots):
    robot = robots("panda", "panda_link8")
    rng = np.random.default_rng(6)
    q = robot.random_joint_positions(6, rng)
    models = [PositionMeasurements(q, rng.normal(0, 0.5, (6, 2, 3)), 1e-5, session=s) for s in ("s1", "s2")]
    param = campaign_parametrisation(robot, models, remounted=True).with_joint_errors(MODELS)
    weights = param.names[param.error_slice]
    assert len(weights) == len(set(weights)) and all(not n.startswith("session.") for n in weights)
    for view in param.sessions:
        assert view.param.names[view.param.error_slice] == weights
        assert list(view.indices[view.param.error_slice]) == list(range(param.error_slice.start, param.size))
    phi = param.nominal.copy()
    for view in param.sessions:
        local = view.param.with_base_and_tool(view.local(phi), random_se3(rng), rng.uniform(-0.1, 0.1, (2, 3)))
        phi[view.indices] = local
    phi = _weights(param, phi, rng)
    for model in bind(param, models):
        _assert_jacobian(model, param, phi)


def test_two_tracker_sessions_recover_a_harmonic_truth(robots):
    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(1)
    truth = perturbed_truth(robot, rng, Perturbation(harmonic=1e-3), n_markers=2)
    truths = session_truths(truth, 2, rng, remounted=False)
    noise = 20e-6
    result = calibrate(robot, simulate_sessions(truths, 50, noise, rng), joint_errors=(Harmonic(),))
    assert result.converged and [s.name for s in result.param.sessions] == ["s1", "s2"]
    off = []
    for term, weight in zip(truth.joint_errors.terms, truth.joint_errors.weights):
        i = result.param.index(f"{robot.chain[term.joint].name}.{term.kind}")
        if result.identifiability.identified[i] and not abs(result.phi[i] - weight) < 3 * result.std[i]:
            off.append((term.kind, weight, result.phi[i], result.std[i]))
    assert not off
    view = result.param.session("s1")
    q = robot.random_joint_positions(200, rng, 0.05)
    measured = truths[0].measure(q, noise, rng)
    errors = PositionMeasurements(q, measured).position_errors(view.param, view.local(result.phi))
    assert rms(errors) < 1.15 * np.sqrt(3) * noise


@pytest.mark.parametrize("name, tool", [("ur10", "tool0"), ("panda", "panda_link8")])
def test_bearing_and_image_rows_joint_error_columns_match_central_differences(robots, name, tool):
    """Angles and pixels reach the joint errors through the targets' chain rule, like the point rows."""
    import pinocchio as pin

    from pincal.campaigns.cameras import WRIST_CAMERA, looking_at, marker_body
    from pincal.measurements.bearing import ARCSEC, Bearings, angles_of
    from pincal.measurements.image import ImagePoints

    robot = robots(name, tool)
    rng = np.random.default_rng(8)
    q = robot.random_joint_positions(1, rng, 0.2) + rng.uniform(-0.1, 0.1, (5, len(robot.chain)))
    param = parametrise(robot, 3, joint_errors=MODELS)
    phi = _weights(param, param.with_base_and_tool(param.nominal, random_se3(rng), rng.uniform(-0.1, 0.1, (3, 3))), rng)
    angles = angles_of(Bearings(q, np.zeros((5, 3, 2))).targets(param, phi)) + rng.normal(0, 1e-3, (5, 3, 2))
    _assert_jacobian(Bearings(q, angles, 5 * ARCSEC), param, phi)

    param = parametrise(robot, 0, "pose", (), 1, joint_errors=MODELS)
    layout = marker_body(rng)
    phi = _weights(param, param.with_base_and_tool(param.nominal, pin.SE3.Identity(), param.tool_placement(param.nominal, 0)), rng)
    probe = ImagePoints(q, np.zeros((5, 8, 2)), layout, WRIST_CAMERA, "fixed", 0.3)
    p, _ = probe._probe.predict_frames(param, phi)
    base = looking_at(p[0, 0] + np.array([1.2, 0.5, 0.6]), p[0, 0]).inverse()  # a camera that sees the target
    phi = param.with_base_and_tool(phi, base, param.tool_placement(phi, 0))
    pixels = probe.predict(param, phi) + rng.normal(0.0, 2.0, (5, 8, 2))
    _assert_jacobian(ImagePoints(q, pixels, layout, WRIST_CAMERA, "fixed", 0.3), param, phi)
