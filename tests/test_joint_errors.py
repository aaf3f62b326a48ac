"""Joint errors beyond geometry: features, kinematics, analytic Jacobian columns, identifiability, bounds, files."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from conftest import frame_positions, random_se3
from jacobian_check import central_differences, mismatched_columns
from pincal.fit.calibration import calibrate
from pincal.errors import PincalError, RobotError
from pincal.model.joint_correction import JointErrorCorrection, correction_from_document
from pincal.model.joint_errors import Compliance, Harmonic, Payload, model_terms
from pincal.measurements import PoseMeasurements, PositionMeasurements
from pincal.model.parametrisation import parametrise
from pincal.fit.prior import DEFAULT_PRIOR
from pincal.campaigns.simulate import Perturbation, perturbed_truth, simulate_campaign

ARMS = [("ur10", "tool0"), ("panda", "panda_link8"), ("tiago", "arm_tool_link")]
MODELS = (Harmonic(2), Compliance(Payload(2.0, (0.01, -0.02, 0.05))))
STEP = 1e-6


def _generic(robot, rng, models=MODELS, n_markers=2, tool="points"):
    """A parametrisation with joint errors and a generic phi (geometry off nominal, weights of about 1 mrad)."""
    param = parametrise(robot, n_markers, tool, joint_errors=models)
    phi = param.nominal.copy()
    for block in param.joint_slices:
        phi[block] += rng.normal(0.0, 1e-2, block.stop - block.start)
    phi[param.error_slice] = [rng.normal(0.0, 1e-3) / t.scale for t in param.error_terms]
    frame = random_se3(rng) if tool == "pose" else rng.uniform(-0.1, 0.1, (n_markers, 3))
    return param, param.with_base_and_tool(phi, random_se3(rng), frame)


def test_features_are_the_harmonics_and_the_gravity_torques(robots):
    robot = robots("panda", "panda_link8")
    rng = np.random.default_rng(0)
    q = robot.random_joint_positions(5, rng)
    harmonic = Harmonic(2)
    terms = harmonic.terms(robot)
    assert [t.kind for t in terms[:4]] == ["harmonic.sin1", "harmonic.cos1", "harmonic.sin2", "harmonic.cos2"]
    features = harmonic.features(robot, terms, q)
    np.testing.assert_array_equal(features[2], np.sin(2 * q[:, 0]))
    np.testing.assert_array_equal(features[-1], np.cos(2 * q[:, -1]))

    payload = Payload(2.0, (0.0, 0.0, 0.1))
    compliance = Compliance(payload)
    model = pin.Model(robot.chain_model)
    last = robot.chain[-1].index
    model.appendBodyToJoint(last, pin.Inertia(2.0, robot.tool_in_last_joint.act(np.array([0.0, 0.0, 0.1])),
                                              np.zeros((3, 3))), pin.SE3.Identity())
    data = model.createData()
    expected = -np.array([pin.computeGeneralizedGravity(model, data, c) for c in robot.configuration(q)]).T
    np.testing.assert_allclose(compliance.torques(robot, q), expected, rtol=1e-12, atol=1e-12)
    # A mass per row: the same torques, row by row.
    per_row = Compliance(Payload(0.0, (0.0, 0.0, 0.1), per_row=True)).torques(robot, q, np.full(5, 2.0))
    np.testing.assert_allclose(per_row, expected, rtol=1e-10, atol=1e-10)
    # Gravity pulls the shoulder down: with the arm held out horizontally, the torque is not zero and
    # joint 1 (vertical axis) carries none, so it gets no compliance term.
    assert robot.chain[0].name not in {robot.chain[t.joint].name for t in compliance.terms(robot)}
    assert all(t.lower == 0.0 and t.unit == "rad/(N m)" for t in compliance.terms(robot))


def test_a_urdf_without_inertias_is_refused_for_compliance(robots):
    robot = robots("fanuc_r2000ic_165f", "tool0")
    with pytest.raises(RobotError, match="carries no inertias"):
        Compliance().terms(robot)
    assert Harmonic().terms(robot)  # harmonics need none


@pytest.mark.parametrize("name, tool", ARMS, ids=[a for a, _ in ARMS])
def test_predictions_are_pinocchio_at_the_corrected_angles(robots, name, tool):
    """The chain driven by reading + correction (sines and cosines by the angle-sum formulas) is Pinocchio's FK there."""
    robot = robots(name, tool)
    rng = np.random.default_rng(1)
    param, phi = _generic(robot, rng)
    q = robot.random_joint_positions(20, rng)
    predicted = PositionMeasurements(q, np.zeros((20, 2, 3)), 1.0).predict(param, phi)
    corrections = param.joint_corrections(phi, param.error_features(q)).T
    assert np.abs(corrections).max() > 1e-4  # the test would pass without corrections otherwise
    points = param.tool_points(phi) @ robot.tool_in_last_joint.rotation.T + robot.tool_in_last_joint.translation
    last = robot.chain[-1].index
    model = param.model(phi)
    model.addFrame(pin.Frame("probe", last, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    in_root = frame_positions(model, model.getFrameId("probe"), robot.configuration(q + corrections), points)
    base = param.base_placement(phi)
    np.testing.assert_allclose(predicted, in_root @ base.rotation.T + base.translation, rtol=0, atol=1e-12)
    correction = JointErrorCorrection(robot, param.error_models, param.error_terms, phi[param.error_slice])
    np.testing.assert_allclose(correction(q), corrections, rtol=0, atol=1e-15)


def weight_steps(param) -> np.ndarray:
    """(P,) central-difference steps: each joint error weight stepped in its own scale."""
    steps = np.full(param.size, STEP)
    steps[param.error_slice] = [STEP / t.scale for t in param.error_terms]
    return steps


def _numeric_jacobian(measurements, param, phi):
    return central_differences(measurements, param, phi, weight_steps(param))


def _worst_columns(analytic, check, names, model_rtol=0.0):
    return mismatched_columns(analytic, check, names, model_rtol)


@pytest.mark.parametrize("name, tool", ARMS, ids=[a for a, _ in ARMS])
def test_position_jacobian_columns_of_joint_errors_match_central_differences(robots, name, tool):
    robot = robots(name, tool)
    rng = np.random.default_rng(2)
    param, phi = _generic(robot, rng)
    q = robot.random_joint_positions(10, rng)
    measurements = PositionMeasurements(q, rng.normal(0.0, 0.5, (10, 2, 3)), 1e-4)
    residual, jacobian = measurements.linearize(param, phi)
    np.testing.assert_allclose(residual, measurements.compute_error(param, phi), rtol=0, atol=1e-9)
    assert not _worst_columns(jacobian, _numeric_jacobian(measurements, param, phi), param.names)
    errors = jacobian[:, param.error_slice]
    assert np.all(np.abs(errors).max(axis=0) > 0)  # every weight moves the tool


def test_pose_jacobian_columns_of_joint_errors_match_central_differences(robots):
    robot = robots("panda", "panda_link8")
    rng = np.random.default_rng(3)
    param, phi = _generic(robot, rng, tool="pose", n_markers=0)
    q = robot.random_joint_positions(10, rng)
    blank = PoseMeasurements(q, np.zeros((10, 3)), np.tile(np.eye(3), (10, 1, 1)), 1e-4, 0.2)
    positions, rotations = blank.predict(param, phi)
    measurements = PoseMeasurements(q, positions + rng.normal(0, 1e-3, positions.shape), rotations, 1e-4, 0.2)
    _, jacobian = measurements.linearize(param, phi)
    assert not _worst_columns(jacobian, _numeric_jacobian(measurements, param, phi), param.names)


def test_jacobian_check_catches_a_wrong_feature(robots):
    """The column check can fail: features of the other joint's reading give columns off by far more than 1e-6."""
    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(4)
    param, phi = _generic(robot, rng, models=(Harmonic(),))
    q = robot.random_joint_positions(10, rng)
    measurements = PositionMeasurements(q, rng.normal(0.0, 0.5, (10, 2, 3)), 1e-4)
    _, jacobian = measurements.linearize(param, phi)
    wrong = jacobian.copy()
    features = param.error_features(q)
    offsets = param.error_offset_rows
    for t in range(2):  # shoulder_pan's terms, with the elbow's features
        column = jacobian[:, offsets[t]].reshape(10, 2, 3) * features[t + 4][:, None, None]
        wrong[:, param.error_slice.start + t] = column.reshape(-1)
    assert set(_worst_columns(wrong, _numeric_jacobian(measurements, param, phi), param.names)) == {
        "shoulder_pan_joint.harmonic.sin1", "shoulder_pan_joint.harmonic.cos1"}


def test_prismatic_joints_get_no_joint_error_terms(prismatic_arm):
    terms = model_terms(prismatic_arm, (Harmonic(),))
    assert {prismatic_arm.chain[t.joint].name for t in terms} == {"j1", "j3", "j5"}


def test_priors_and_bounds_of_the_weights(robots):
    robot = robots("panda", "panda_link8")
    param = parametrise(robot, 1, joint_errors=(Harmonic(), Compliance()))
    sigmas = DEFAULT_PRIOR.sigmas(param)
    for t, term in enumerate(param.error_terms):
        i = param.error_slice.start + t
        assert param.parameters[i].block == "error" and param.parameters[i].joint == robot.chain[term.joint].name
        expected = DEFAULT_PRIOR.harmonic if term.model == "harmonic" else DEFAULT_PRIOR.deflection / term.scale
        assert sigmas[i] == expected
        assert param.lower_bounds()[i] == (0.0 if term.model == "compliance" else -np.inf)
    assert param.index("panda_joint2.harmonic.cos1") == param.names.index("panda_joint2.harmonic.cos1")
    # Names are exact: panda_joint1's terms do not match panda_joint1x-like names by substring.
    assert "panda_joint1.compliance" not in param.names  # vertical axis: no gravity torque


def test_a_still_joint_s_harmonics_merge_with_its_offset(robots):
    """A joint that never moves: its sine and cosine are constants, their columns its offset's times a number."""
    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(5)
    truth = perturbed_truth(robot, rng)
    q = robot.random_joint_positions(60, rng, 0.05)
    q[:, 3] = 0.7
    result = calibrate(robot, PositionMeasurements(q, truth.measure(q, 1e-5, rng)), joint_errors=(Harmonic(),))
    merged = {u.name: u.merges_with for u in result.identifiability.unidentifiable}
    for kind in ("sin1", "cos1"):
        assert merged[f"wrist_1_joint.harmonic.{kind}"][0] == "wrist_1_joint.offset", merged
    # Barely moving (1 mrad span): each term merges with the offset, exactly or at the noise level (weak, with why).
    q[:, 3] = 0.7 + rng.uniform(0.0, 1e-3, len(q))
    result = calibrate(robot, PositionMeasurements(q, truth.measure(q, 1e-5, rng)), joint_errors=(Harmonic(),))
    reasons = {w.name: w.reason for w in result.identifiability.weak}
    merged = {u.name: u.merges_with for u in result.identifiability.unidentifiable}
    for kind in ("sin1", "cos1"):
        name = f"wrist_1_joint.harmonic.{kind}"
        assert ("wrist_1_joint.offset" in merged.get(name, ()) or
                "merge with its encoder offset wrist_1_joint.offset" in reasons.get(name, "")), (merged, reasons)
    assert "wrist_1_joint.harmonic.sin1" in reasons


def test_negative_compliances_are_held_at_zero(robots):
    """A truth whose elbow gives way against gravity (not physical): its compliance stays at 0, named and not free."""
    robot = robots("panda", "panda_link8")
    rng = np.random.default_rng(6)
    truth = perturbed_truth(robot, rng, Perturbation(compliance=5e-5))
    weights = truth.joint_errors.weights.copy()
    elbow = [robot.chain[t.joint].name for t in truth.joint_errors.terms].index("panda_joint4")
    weights[elbow] = -1e-4
    from dataclasses import replace

    truth = replace(truth, joint_errors=replace(truth.joint_errors, weights=weights))
    data = simulate_campaign(truth, 60, 1e-5, rng)
    result = calibrate(robot, data, joint_errors=(Compliance(),))
    name = "panda_joint4.compliance"
    i = result.param.index(name)
    assert name in result.identifiability.at_bound
    assert result.phi[i] == 0.0 and np.isnan(result.std[i]) and not result.identifiability.free[i]
    others = [result.param.index(f"{robot.chain[t.joint].name}.compliance") for t in truth.joint_errors.terms]
    assert np.all(result.phi[others] >= 0.0)


def test_correction_document_round_trips(robots):
    robot = robots("tiago", "arm_tool_link")
    rng = np.random.default_rng(7)
    terms = model_terms(robot, MODELS)
    correction = JointErrorCorrection(robot, MODELS, terms, rng.normal(0.0, 1e-4, len(terms)))
    document = correction.as_document()
    assert document["kind"] == "joint-errors" and set(document["joints"]) == set(robot.joint_names)
    assert "formula" in document and document["units"]["compliance"] == "rad/(N m)"
    back = correction_from_document(document, robot, "test")
    q = robot.random_joint_positions(30, rng)
    np.testing.assert_allclose(back(q), correction(q), rtol=0, atol=1e-15)
    document["joints"][robot.joint_names[2]]["harmonic.sin3"] = 1.0
    with pytest.raises(PincalError, match="unknown kind"):
        correction_from_document(document, robot, "test")
    with pytest.raises(PincalError, match="models"):
        correction_from_document({"kind": "joint-errors", "joints": {}}, robot, "test")


def test_result_keeps_its_model_geometric_and_predicts_with_everything(robots):
    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(8)
    truth = perturbed_truth(robot, rng, Perturbation(harmonic=1e-3))
    result = calibrate(robot, simulate_campaign(truth, 60, 1e-5, rng), joint_errors=(Harmonic(),))
    q = robot.random_joint_positions(50, rng)
    exact = truth.measure(q)[:, 0]
    assert np.abs(result.predict(q)[:, 0] - exact).max() < 1e-4  # the noise level, not the harmonics'
    np.testing.assert_allclose(result.joint_correction(q), truth.joint_errors(q), atol=1e-4)
    # result.model() is the geometry alone: the prediction with the joint error weights at zero.
    phi = result.phi.copy()
    phi[result.param.error_slice] = 0.0
    geometric = PositionMeasurements(q, np.zeros((50, 1, 3)), 1.0).predict(result.param, phi)[:, 0]
    model = result.model()
    in_root = frame_positions(model, model.getFrameId(robot.tool_frame), robot.full_configuration(q), result.tool_points)
    base = result.base_placement
    np.testing.assert_allclose(in_root[:, 0] @ base.rotation.T + base.translation, geometric, rtol=0, atol=1e-12)
    assert np.abs(geometric - result.predict(q)[:, 0]).max() > 1e-3  # the harmonics move the tool millimetres


def test_robust_loss_and_figures_with_joint_errors(robots):
    """Outliers are named with joint errors in the fit, the harmonics still recovered; the report draws their figures."""
    from pincal.report.figures import figure_names, render_figures
    from pincal.report.document import report_dict
    from pincal.fit.robust import RobustLoss

    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(9)
    truth = perturbed_truth(robot, rng, Perturbation(harmonic=1e-3))
    data = simulate_campaign(truth, 60, 1e-5, rng)
    points = data.points.copy()
    points[[5, 17, 40], 0] += 3e-3
    result = calibrate(robot, PositionMeasurements(data.joint_positions, points, 1e-5), robust=RobustLoss(),
                       joint_errors=(Harmonic(),))
    assert result.outliers[0].tolist() == [5, 17, 40]
    for term, weight in zip(truth.joint_errors.terms, truth.joint_errors.weights):
        i = result.param.index(f"{robot.chain[term.joint].name}.{term.kind}")
        assert abs(result.phi[i] - weight) < 3 * result.std[i]
    names = [f.name for f in render_figures(result, report_dict(result))]
    assert names[-1] == "11_joint_corrections" and "05_residuals_against_joints" in names
    assert set(names) <= set(figure_names())  # a --figures folder declares them before the fit
