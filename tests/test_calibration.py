"""End-to-end calibration on simulated campaigns with known truth."""

from __future__ import annotations

import difflib
import re

import numpy as np
import pytest

from conftest import frame_positions, rms
from pincal.fit.calibration import calibrate
from pincal.model.robot import load_robot
from pincal.campaigns.simulate import Perturbation, perturbed_truth, simulate_campaign

N_HELD_OUT = 200


def _campaign(robot, seed, n_rows, noise, perturbation=Perturbation(), n_markers=1):
    rng = np.random.default_rng(seed)
    truth = perturbed_truth(robot, rng, perturbation, n_markers=n_markers)
    measurements = simulate_campaign(truth, n_rows, noise, rng)
    held_out = robot.random_joint_positions(N_HELD_OUT, np.random.default_rng(seed + 1000))
    return truth, measurements, held_out


def _measurement_frame_positions(model, frame_id, configurations, base, tool_points):
    in_root = frame_positions(model, frame_id, configurations, tool_points)
    return in_root @ base.rotation.T + base.translation


# --------------------------------------------------------------------------- UR10, factory-like


@pytest.fixture(scope="module", params=[0, 1, 2], ids=lambda s: f"seed{s}")
def ur10_factory(request, robots):
    robot = robots("ur10", "tool0")
    truth, measurements, held_out = _campaign(robot, request.param, n_rows=60, noise=20e-6)
    result = calibrate(robot, measurements)
    return robot, truth, measurements, held_out, result


def test_ur10_factory_calibration_statistics(ur10_factory):
    robot, truth, measurements, held_out, result = ur10_factory
    assert result.converged
    assert result.rms_before > 1e-3
    # Residual 3D RMS close to the noise's sqrt(3) * 20 um (fewer dof after the fit).
    assert 20e-6 < result.rms_after < 40e-6
    assert 0.7 < result.noise < 1.3
    assert result.identifiability.n_identifiable == 27


def test_ur10_corrected_urdf_predicts_held_out(ur10_factory, tmp_path):
    robot, truth, _, held_out, result = ur10_factory
    path = tmp_path / "cal.urdf"
    result.write_urdf(path)
    reloaded = load_robot(str(path), "tool0")
    assert reloaded.joint_names == robot.joint_names

    expected = truth.measure(held_out)  # noise-free
    q = reloaded.configuration(held_out)
    calibrated = _measurement_frame_positions(
        reloaded.chain_model, reloaded.tool_frame_id, q, result.base_placement, result.tool_points
    )
    assert rms(calibrated - expected) < 20e-6
    # The result's own prediction is the same thing.
    assert rms(result.predict(held_out) - calibrated) < 1e-9

    # The nominal geometry with the same base and markers is much worse.
    nominal = _measurement_frame_positions(
        robot.chain_model, robot.tool_frame_id, robot.configuration(held_out), result.base_placement, result.tool_points
    )
    assert rms(nominal - expected) > 1e-3

    # The reloaded URDF is the calibrated chain model, to rounding.
    points = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.1]])
    from_urdf = frame_positions(reloaded.chain_model, reloaded.tool_frame_id, q, points)
    chain = result.chain_model()
    from_result = frame_positions(chain, chain.getFrameId("tool0"), robot.configuration(held_out), points)
    assert np.abs(from_urdf - from_result).max() < 1e-9


def test_ur10_full_model_matches_chain_model(ur10_factory):
    """result.model() (full Pinocchio model) and result.chain_model() agree on the tool frame."""
    from conftest import full_configuration

    robot, _, _, held_out, result = ur10_factory
    full = result.model()
    chain = result.chain_model()
    points = np.array([[0.0, 0.0, 0.0], [0.1, 0.2, 0.3]])
    a = frame_positions(full, full.getFrameId("tool0"), full_configuration(robot, held_out[:50]), points)
    b = frame_positions(chain, chain.getFrameId("tool0"), robot.configuration(held_out[:50]), points)
    assert np.abs(a - b).max() < 1e-12


def _changed_lines(original: list[str], corrected: list[str]) -> list[tuple[int, str, str]]:
    """(original line index, old line, new line) of every change; insertions/deletions fail."""
    changed = []
    for tag, i1, i2, j1, j2 in difflib.SequenceMatcher(None, original, corrected, autojunk=False).get_opcodes():
        if tag == "equal":
            continue
        assert tag == "replace" and i2 - i1 == j2 - j1, (tag, original[i1:i2], corrected[j1:j2])
        changed += [(i, original[i], corrected[j]) for i, j in zip(range(i1, i2), range(j1, j2))]
    return changed


def _enclosing_joint(lines: list[str], index: int) -> str | None:
    """The name of the <joint> element whose body contains line ``index``."""
    for i in range(index, -1, -1):
        if i != index and re.search(r"</joint\s*>", lines[i]):
            return None
        match = re.search(r"<joint\b[^>]*\bname\s*=\s*[\"']([^\"']+)[\"']", lines[i])
        if match:
            return match.group(1)
    return None


def _check_urdf_diff(robot, result, tmp_path):
    path = tmp_path / "cal.urdf"
    result.write_urdf(path)
    original = robot.urdf_path.read_text().splitlines()
    corrected = path.read_text().splitlines()
    assert len(original) == len(corrected)
    changed = _changed_lines(original, corrected)
    joints, values = [], {}
    for index, old, new in changed:
        assert "<origin" in old and "<origin" in new, (old, new)
        # Outside the xyz / rpy values, the line is kept byte for byte.
        strip = lambda line: re.sub(r"(xyz|rpy)\s*=\s*([\"'])[^\"']*\2", r"\1=", line)
        assert strip(old) == strip(new), (old, new)
        joints.append(_enclosing_joint(original, index))
        values[joints[-1]] = (_origin_numbers(old), _origin_numbers(new))
    # Only chain joints, each origin at most once. Every chain joint but the first
    # changed (the truth perturbs all of them); the first joint's placement merges
    # with the base block (its offset is unidentifiable), so its origin keeps its
    # value (the text may be re-printed, e.g. "0 0 0.333" -> "0.0 0.0 0.333").
    assert len(joints) == len(set(joints))
    assert set(joints) <= set(robot.joint_names)
    assert set(joints) >= set(robot.joint_names[1:])
    first = robot.joint_names[0]
    if first in values:
        np.testing.assert_allclose(values[first][1], values[first][0], rtol=0, atol=1e-12)
    for joint in robot.joint_names[1:]:
        assert np.abs(values[joint][1] - values[joint][0]).max() > 1e-7, joint


def _origin_numbers(line: str) -> np.ndarray:
    """The six numbers xyz + rpy of an <origin> line (missing attributes are zero)."""
    out = []
    for attribute in ("xyz", "rpy"):
        match = re.search(attribute + r"\s*=\s*([\"'])([^\"']*)\1", line)
        out += [float(v) for v in match.group(2).split()] if match else [0.0, 0.0, 0.0]
    return np.array(out)


def test_ur10_corrected_urdf_changes_only_chain_origins(ur10_factory, tmp_path):
    robot, _, _, _, result = ur10_factory
    _check_urdf_diff(robot, result, tmp_path)


# --------------------------------------------------------------------------- parameter recovery


@pytest.fixture(scope="module", params=[("panda", "panda_link8"), ("tiago", "arm_tool_link")], ids=["panda", "tiago"])
def precise(request, robots):
    robot = robots(*request.param)
    truth, measurements, held_out = _campaign(robot, 42, n_rows=80, noise=1e-6)
    return robot, truth, measurements, held_out, calibrate(robot, measurements)


def test_precise_calibration_predicts_held_out(precise):
    robot, truth, _, held_out, result = precise
    assert result.converged
    assert rms(result.predict(held_out) - truth.measure(held_out)) < 5e-6
    assert result.rms_before > 100 * result.rms_after


def test_precise_calibration_std(precise):
    robot, truth, _, _, result = precise
    free = result.identifiability.free
    assert free.sum() == result.identifiability.n_identifiable
    assert np.all(np.isfinite(result.std[free])) and np.all(result.std[free] > 0.0)
    assert (~free).any() and np.all(np.isnan(result.std[~free]))  # unknown, not "known to zero"
    assert np.all(np.diag(result.covariance)[~free] == 0.0)
    table = result.parameter_table()
    assert [row["name"] for row in table] == list(result.param.names)
    for row, f, s in zip(table, free, result.std):
        assert row["identifiable"] == bool(f)
        assert row["std"] == (pytest.approx(float(s)) if f else None)


def test_precise_calibration_urdf_diff(precise, tmp_path):
    robot, _, _, _, result = precise
    _check_urdf_diff(robot, result, tmp_path)


def test_precise_calibration_recovers_true_origins(precise, tmp_path):
    """Written and reloaded, the calibrated URDF is the true robot up to base/tool merges."""
    robot, truth, _, held_out, result = precise
    path = tmp_path / "cal.urdf"
    result.write_urdf(path)
    reloaded = load_robot(str(path), robot.tool_frame)
    calibrated = _measurement_frame_positions(
        reloaded.chain_model, reloaded.tool_frame_id, reloaded.configuration(held_out),
        result.base_placement, result.tool_points,
    )
    assert rms(calibrated - truth.measure(held_out)) < 5e-6


# --------------------------------------------------------------------------- bad start


def test_convergence_from_a_worse_start(robots):
    robot = robots("ur10", "tool0")
    truth, measurements, held_out = _campaign(
        robot, 5, n_rows=100, noise=10e-6, perturbation=Perturbation(translation=5e-3, rotation=10e-3, offset=30e-3)
    )
    result = calibrate(robot, measurements)
    assert result.converged, [s.solver.message for s in result.stages]
    assert result.rms_before > 5e-3
    assert rms(result.predict(held_out) - truth.measure(held_out)) < 20e-6


# --------------------------------------------------------------------------- encoder offsets


def test_encoder_offsets_recovered(robots):
    robot = robots("ur10", "tool0")
    truth, measurements, held_out = _campaign(robot, 9, n_rows=60, noise=10e-6, perturbation=Perturbation(0.0, 0.0, 2e-3))
    result = calibrate(robot, measurements)
    assert result.converged
    param = result.param
    middle = ["shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint"]
    identifiable_offsets = [
        j for j in robot.joint_names if result.identifiability.free[param.index(f"{j}.offset")]
    ]
    assert identifiable_offsets == middle
    errors, true = [], []
    for joint in middle:
        i = param.index(f"{joint}.offset")
        std = result.std[i]
        assert 0.0 < std < 2e-4, (joint, std)
        error = result.offsets[joint] - truth.offsets[joint]
        assert abs(error) < 3.0 * std, (joint, result.offsets[joint], truth.offsets[joint], std)
        errors.append(error)
        true.append(truth.offsets[joint])
    # The offsets are really recovered (not left at zero with a large std).
    assert np.linalg.norm(errors) < 0.05 * np.linalg.norm(true)
    assert rms(result.predict(held_out) - truth.measure(held_out)) < 20e-6


# --------------------------------------------------------------------------- prismatic joints inside the chain


def test_prismatic_arm_calibration(prismatic_arm):
    robot = prismatic_arm
    truth, measurements, held_out = _campaign(robot, 1, n_rows=80, noise=1e-6)
    result = calibrate(robot, measurements)
    assert result.converged, [s.solver.message for s in result.stages]
    assert rms(result.predict(held_out) - truth.measure(held_out)) < 5e-6
