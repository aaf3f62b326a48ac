"""Tests for pincal.fit.identifiability: Everett's parameter counts and merges."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import ARM_IDS, ARMS, random_se3
from pincal.fit.calibration import calibrate
from pincal.errors import DataError, IdentifiabilityError
from pincal.fit.identifiability import identify
from pincal.measurements import PositionMeasurements
from pincal.model.parametrisation import parametrise
from pincal.campaigns.simulate import perturbed_truth

N_ROWS = 60


def _identifiability(robot, n_markers: int, seed: int = 0, same_configuration: bool = False):
    rng = np.random.default_rng(seed)
    param = parametrise(robot, n_markers)
    points = rng.uniform(-0.1, 0.1, (n_markers, 3)) + np.array([0.0, 0.0, 0.05])
    phi = param.with_base_and_tool(param.nominal, random_se3(rng, 2.0), points)
    readings = robot.random_joint_positions(N_ROWS, rng, margin=0.05)
    if same_configuration:
        readings = np.repeat(readings[:1], N_ROWS, axis=0)
    measurements = PositionMeasurements(readings, np.zeros((N_ROWS, n_markers, 3)))
    _, jacobian = measurements.linearize(param, phi)
    return param, identify(jacobian, param)


def _everett(robot, n_markers: int) -> int:
    revolute = sum(not j.prismatic for j in robot.chain)
    prismatic = robot.n_joints - revolute
    return 4 * revolute + 2 * prismatic + 3 * n_markers


@pytest.mark.parametrize("n_markers", [1, 3])
@pytest.mark.parametrize("name, tool", ARMS, ids=ARM_IDS)
def test_everett_count(robots, name, tool, n_markers):
    robot = robots(name, tool)
    param, ident = _identifiability(robot, n_markers)
    assert ident.n_identifiable == _everett(robot, n_markers)
    assert ident.free.shape == (param.size,)
    assert len(ident.unidentifiable) == param.size - ident.n_identifiable
    assert {u.name for u in ident.unidentifiable} == {n for n, f in zip(param.names, ident.free) if not f}
    assert ident.singular_values.size == ident.n_identifiable
    assert np.isfinite(ident.condition_number)
    # Base and tool are always fully identifiable: they come first in the preference order.
    assert ident.free[param.base_slice].all()
    assert ident.free[param.tool_slice].all()
    # Everything merged merges with identifiable parameters.
    identifiable = set(ident.identifiable_names)
    for u in ident.unidentifiable:
        assert u.merges_with, u
        assert set(u.merges_with) <= identifiable


def test_everett_count_values(robots):
    assert _everett(robots("ur10", "tool0"), 1) == 27
    assert _everett(robots("tiago", "arm_tool_link"), 1) == 33
    assert _identifiability(robots("ur10", "tool0"), 1)[1].n_identifiable == 27
    assert _identifiability(robots("tiago", "arm_tool_link"), 1)[1].n_identifiable == 33


@pytest.mark.parametrize("seed", [0, 1])
def test_ur10_unidentifiable_parameters(robots, seed):
    param, ident = _identifiability(robots("ur10", "tool0"), 1, seed=seed)
    merges = {u.name: u.merges_with for u in ident.unidentifiable}
    assert set(merges) == {"shoulder_pan_joint.offset", "shoulder_lift_joint.d", "wrist_3_joint.offset"}
    for name in ("shoulder_pan_joint.offset", "shoulder_lift_joint.d"):
        assert merges[name] and all(m.startswith("base.") for m in merges[name]), merges[name]
    assert merges["wrist_3_joint.offset"]
    assert all(m.startswith("marker1.") for m in merges["wrist_3_joint.offset"]), merges["wrist_3_joint.offset"]


def test_ur10_three_markers_same_unidentifiable_parameters(robots):
    param, ident = _identifiability(robots("ur10", "tool0"), 3)
    merges = {u.name: u.merges_with for u in ident.unidentifiable}
    assert set(merges) == {"shoulder_pan_joint.offset", "shoulder_lift_joint.d", "wrist_3_joint.offset"}
    assert all(m.startswith("marker") for m in merges["wrist_3_joint.offset"])


def test_candidates_restrict_the_free_set(robots):
    robot = robots("ur10", "tool0")
    param = parametrise(robot)
    rng = np.random.default_rng(3)
    phi = param.with_base_and_tool(param.nominal, random_se3(rng, 2.0), rng.uniform(-0.1, 0.1, (1, 3)))
    readings = robot.random_joint_positions(N_ROWS, rng)
    _, jacobian = PositionMeasurements(readings, np.zeros((N_ROWS, 1, 3))).linearize(param, phi)
    candidates = np.array([p.block != "joint" or p.kind == "offset" for p in param.parameters])
    ident = identify(jacobian, param, candidates)
    assert not ident.free[~candidates].any()
    names = set(ident.identifiable_names)
    assert names == {n for n, c in zip(param.names, candidates) if c} - {"shoulder_pan_joint.offset", "wrist_3_joint.offset"}
    # Non-candidates are not listed as unidentifiable.
    assert {u.name for u in ident.unidentifiable} == {"shoulder_pan_joint.offset", "wrist_3_joint.offset"}


def test_same_configuration_identifies_only_the_base(robots):
    param, ident = _identifiability(robots("ur10", "tool0"), 1, same_configuration=True)
    # Three residuals repeated: rank 3, taken in preference order from the base block.
    assert ident.n_identifiable == 3
    assert all(n.startswith("base.") for n in ident.identifiable_names)
    assert not any(ident.free[s].any() for s in param.joint_slices)


@pytest.mark.parametrize("name, tool", [ARMS[0], ARMS[1]], ids=[ARM_IDS[0], ARM_IDS[1]])
def test_calibrate_rejects_identical_rows(robots, name, tool):
    """40 rows at one configuration: the tool positions do not span a plane, registration refuses.

    (calibrate registers the base and tool before any identifiability check, so
    the IdentifiabilityError of pincal.fit.registration is what applies, not DataError.)
    """
    robot = robots(name, tool)
    rng = np.random.default_rng(0)
    truth = perturbed_truth(robot, rng)
    readings = np.repeat(robot.random_joint_positions(1, rng, margin=0.1), 40, axis=0)
    points = truth.measure(readings, 1e-5, rng)
    with pytest.raises(IdentifiabilityError) as info:
        calibrate(robot, PositionMeasurements(readings, points, sigma=1e-5))
    assert not isinstance(info.value, DataError)
    assert "\n" not in str(info.value)


def test_calibrate_rejects_too_few_rows(robots):
    """Enough spread to register the base, too few residuals for the parameters: DataError."""
    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(1)
    truth = perturbed_truth(robot, rng)
    readings = robot.random_joint_positions(5, rng, margin=0.1)
    points = truth.measure(readings, 1e-5, rng)
    with pytest.raises(DataError, match="too few measurements"):
        calibrate(robot, PositionMeasurements(readings, points, sigma=1e-5))
