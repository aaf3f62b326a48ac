"""Local blocks eliminated by the Schur complement give the dense path's results (pincal.fit.local_blocks).

Each case is calibrated twice: with the local family eliminated (the
default from LOCAL_MIN parameters on) and with the dense normal equations
(LOCAL_MIN raised out of reach). Both are exact, so they agree to
round-off: parameters, standard deviations, identifiability, singular
values, held-out errors and the predicted accuracy.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

import pincal.fit.local_blocks as local_blocks
from pincal.campaigns.simulate import Plane, perturbed_truth, simulate_campaign, simulate_plane_contacts
from pincal.campaigns.kinds import simulate_sessions
from pincal.fit.calibration import calibrate
from pincal.fit.fold_refit import one_step_cross_validation
from pincal.fit.local_blocks import ArrowNormal, SplitJacobian, local_family
from pincal.fit.model_selection import candidates, select_model
from pincal.fit.robust import RobustLoss
from pincal.fit.uncertainty import uncertainty
from pincal.measurements import MarkerDistance, PositionMeasurements
from pincal.model.joint_errors import Harmonic
from pincal.model.parametrisation import parametrise
from pincal.model.robot import load_robot

TOOLS = {"ur10": "tool0", "panda": "panda_link8"}


def _both(monkeypatch, fit):
    """``fit()`` with the local blocks eliminated, and on the dense path."""
    reduced = fit()
    monkeypatch.setattr(local_blocks, "LOCAL_MIN", 10**9)
    dense = fit()
    monkeypatch.undo()
    return reduced, dense


def _same(reduced, dense, tolerance=1e-9):
    assert reduced.problem.local is not None and dense.problem.local is None
    scale = np.maximum(np.abs(dense.phi), 1.0)
    assert np.max(np.abs(reduced.phi - dense.phi) / scale) < tolerance
    a, b = reduced.identifiability, dense.identifiability
    assert np.array_equal(a.free, b.free) and a.weak == b.weak and a.at_bound == b.at_bound
    # What each merges with (in order of strength: equal strengths, two sessions' bases, may swap by round-off).
    assert [(u.name, set(u.merges_with)) for u in a.unidentifiable] == [(u.name, set(u.merges_with))
                                                                        for u in b.unidentifiable]
    np.testing.assert_allclose(a.singular_values, b.singular_values, rtol=tolerance, atol=tolerance * b.singular_values[0])
    known = np.isfinite(dense.std)
    assert np.array_equal(known, np.isfinite(reduced.std))
    np.testing.assert_allclose(reduced.std[known], dense.std[known], rtol=tolerance)
    np.testing.assert_allclose(reduced.covariance, dense.covariance, rtol=0, atol=tolerance * np.abs(dense.covariance).max())
    assert reduced.noise == pytest.approx(dense.noise, rel=tolerance)
    assert [s.solver.iterations for s in reduced.stages] == [s.solver.iterations for s in dense.stages]


@pytest.mark.parametrize("robot_name", ["ur10", "panda"])
def test_many_markers_as_dense(monkeypatch, robot_name):
    robot = load_robot(robot_name, TOOLS[robot_name])
    rng = np.random.default_rng(3)
    data = simulate_campaign(perturbed_truth(robot, rng, n_markers=25), 14, 1e-5, rng)
    reduced, dense = _both(monkeypatch, lambda: calibrate(robot, data))
    assert reduced.problem.local.kind == "tool" and reduced.problem.local.n_blocks == 25
    _same(reduced, dense)
    folds_reduced, folds_dense = one_step_cross_validation(reduced), one_step_cross_validation(dense)
    np.testing.assert_allclose(folds_reduced.errors_calibrated, folds_dense.errors_calibrated, rtol=0, atol=1e-12)
    ua, ub = uncertainty(reduced), uncertainty(dense)
    assert ua.predicted_rms == pytest.approx(ub.predicted_rms, rel=1e-9)
    assert ua.workspace_rms == pytest.approx(ub.workspace_rms, rel=1e-9)
    assert ua.correlations == pytest.approx(ub.correlations) if ub.correlations else ua.correlations == ()
    assert ua.indices.o5 == pytest.approx(ub.indices.o5, rel=1e-9)


def test_unseen_markers_joint_errors_and_a_robust_loss_as_dense(monkeypatch):
    """Markers missing in some rows (no grid), a joint error stage, a robust loss with an outlier."""
    robot = load_robot("panda", "panda_link8")
    rng = np.random.default_rng(5)
    data = simulate_campaign(perturbed_truth(robot, rng, n_markers=22), 20, 1e-5, rng)
    points = data.points.copy()
    points[rng.random(points.shape[:2]) < 0.15] = np.nan
    points[4, 3] = data.points[4, 3] + 0.01  # one bad point (seen)
    data = PositionMeasurements(data.joint_positions, points, data.sigma)
    reduced, dense = _both(monkeypatch, lambda: calibrate(robot, data, joint_errors=(Harmonic(),),
                                                          robust=RobustLoss("cauchy")))
    _same(reduced, dense, 1e-8)
    assert [list(o) for o in reduced.outliers] == [list(o) for o in dense.outliers] and 4 in reduced.outliers[0]


def test_remounted_sessions_as_dense(monkeypatch):
    """Two sessions with their own markers: blocks of both views in one family."""
    robot = load_robot("ur10", "tool0")
    rng = np.random.default_rng(7)
    first = perturbed_truth(robot, rng, n_markers=12)
    second = replace(first, base=first.base * pin.SE3(pin.exp3(np.array([0.1, -0.2, 0.3])), np.array([0.2, 0.1, -0.1])),
                     tool_points=first.tool_points + rng.normal(0, 0.02, first.tool_points.shape))
    models = simulate_sessions([first, second], 15, 1e-5, rng)
    reduced, dense = _both(monkeypatch, lambda: calibrate(robot, models, remounted=True))
    assert reduced.problem.local.n_blocks == 24
    _same(reduced, dense)


def test_many_planes_as_dense(monkeypatch):
    """Plane contacts on 21 planes beside tracker rows: the planes are the local family."""
    robot = load_robot("ur10", "tool0")
    rng = np.random.default_rng(11)
    truth = perturbed_truth(robot, rng)
    sample = truth.measure(robot.random_joint_positions(300, rng, 0.1))[:, 0]
    planes = []
    for k in range(21):
        normal = rng.normal(size=3)
        normal /= np.linalg.norm(normal)
        planes.append(Plane(f"P{k}", normal, float(normal @ sample[k])))
    contacts = simulate_plane_contacts(truth, tuple(planes), 4, 1e-5, rng)
    tracker = simulate_campaign(truth, 30, 1e-5, rng)
    reduced, dense = _both(monkeypatch, lambda: calibrate(robot, [tracker, contacts]))
    assert reduced.problem.local.kind == "plane"
    _same(reduced, dense, 1e-8)


def test_model_selection_as_dense(monkeypatch):
    robot = load_robot("ur10", "tool0")
    rng = np.random.default_rng(13)
    data = simulate_campaign(perturbed_truth(robot, rng, n_markers=21), 16, 1e-5, rng)
    reduced, dense = _both(monkeypatch, lambda: select_model(robot, data, candidates(robot)[0]))
    assert reduced.chosen == dense.chosen
    for a, b in zip(reduced.scores, dense.scores):
        assert a.name == b.name and a.parameters == b.parameters
        assert a.rms_held_out == pytest.approx(b.rms_held_out, rel=1e-9)


def test_a_scale_bar_between_markers_keeps_the_dense_path():
    """A residual on two marker blocks cannot be eliminated block by block: the dense path is taken, and says so."""
    robot = load_robot("ur10", "tool0")
    rng = np.random.default_rng(17)
    truth = perturbed_truth(robot, rng, n_markers=21)
    data = simulate_campaign(truth, 12, 1e-5, rng)
    length = float(np.linalg.norm(truth.tool_points[0] - truth.tool_points[1]))
    result = calibrate(robot, data, known_distances=[MarkerDistance(0, 1, length)])
    assert result.problem.local is None and result.converged


def test_split_jacobian_is_the_dense_one():
    """The position model's own split, and one cut from a dense Jacobian, rebuild the dense Jacobian exactly."""
    robot = load_robot("panda", "panda_link8")
    rng = np.random.default_rng(19)
    data = simulate_campaign(perturbed_truth(robot, rng, n_markers=21), 9, 1e-5, rng)
    points = data.points.copy()
    points[2, 5] = np.nan
    data = PositionMeasurements(data.joint_positions, points, data.sigma)
    param = parametrise(robot, 21).with_joint_errors((Harmonic(),))
    phi = param.nominal + rng.normal(0, 1e-3, param.size)
    family = local_family(param)
    residual, jacobian = data.linearize(param, phi)
    own = SplitJacobian.from_raw(data.linearize_split(param, phi), family)
    cut = SplitJacobian.from_dense(residual, jacobian, family)
    for split in (own, cut):
        np.testing.assert_array_equal(split.residual, residual)
        np.testing.assert_allclose(split.to_dense(family), jacobian, rtol=0, atol=1e-12 * np.abs(jacobian).max())
    x = rng.normal(size=param.size)
    np.testing.assert_allclose(own.apply(family, x), jacobian @ x, rtol=1e-12, atol=1e-9)
    normal = ArrowNormal.of([own], family)
    np.testing.assert_allclose(normal.diagonal(family), np.sum(jacobian**2, axis=0), rtol=1e-12)
    whole = np.zeros((param.size, param.size))
    g, blocks = family.global_index, family.blocks
    whole[np.ix_(g, g)] = normal.a
    for k, block in enumerate(blocks):
        whole[np.ix_(g, block)] = normal.b[:, k]
        whole[np.ix_(block, g)] = normal.b[:, k].T
        whole[np.ix_(block, block)] = normal.d[k]
    np.testing.assert_allclose(whole, jacobian.T @ jacobian, rtol=0, atol=1e-10 * np.abs(whole).max())


def test_few_markers_take_the_dense_path():
    robot = load_robot("ur10", "tool0")
    assert local_family(parametrise(robot, 19)) is None  # 57 parameters: below LOCAL_MIN
    assert local_family(parametrise(robot, 20)).n_blocks == 20
