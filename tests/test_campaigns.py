"""Campaigns of every kind on ur10, panda and tiago at 20 um: each recovers the true geometry.

(a) three tracker sessions, other placements, markers re-mounted; (b) a
two-socket fixture 50 mm apart at six placements, 40 rows each; (c) ball-bar
lengths from three pivots plus the tool ball seated in those three
reference sockets; (d) rows of two measured frames. Judged by the tool
point on 200 new configurations after a rigid fit of the frame (fixtures
and ball bars have no frame of their own to compare), against the truth.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pincal.fit.calibration import calibrate
from pincal.campaigns.kinds import (
    reachable_points, session_truths, simulate_ball_bar, simulate_fixture, simulate_frames, simulate_reference_points,
    simulate_sessions, two_socket_fixture,
)
from pincal.measurements import PointDistance
from pincal.campaigns.simulate import perturbed_truth
from pincal.transforms import kabsch

ARMS = [("ur10", "tool0"), ("panda", "panda_link8"), ("tiago", "arm_tool_link")]
NOISE = 20e-6
#: 3D RMS of 20 um per coordinate is 35 um: held-out errors at the noise level are below it.
NOISE_LEVEL = 35e-6


def held_out(robot, truth, result, marker: int = 0, session=None, scale: bool = False) -> float:
    """RMS distance [m] between the calibrated and the true tool point on new configurations, after a rigid fit
    (and a scale factor, with ``scale``)."""
    new = robot.random_joint_positions(200, np.random.default_rng(99), 0.05)
    view = result.param.session(session) if session else None
    param, phi = (view.param, view.local(result.phi)) if view else (result.param, result.phi)
    from pincal.fit.result import predict_points

    predicted = predict_points(param, phi, new)[:, marker]
    true = truth.measure(new)[:, marker]
    fit = kabsch(predicted, true)
    centred = (predicted - predicted.mean(axis=0)) @ fit.rotation.T
    factor = np.sum(centred * (true - true.mean(axis=0))) / np.sum(centred**2) if scale else 1.0
    errors = factor * centred + true.mean(axis=0) - true
    return float(np.sqrt(np.mean(np.sum(errors**2, axis=1))))


def _base(result, session: str):
    view = result.param.session(session)
    return view.param.base_placement(view.local(result.phi))


@pytest.mark.parametrize("name, tool", ARMS)
def test_a_three_sessions_remounted(robots, name, tool):
    robot = robots(name, tool)
    rng = np.random.default_rng(1)
    truths = session_truths(perturbed_truth(robot, rng, n_markers=2), 3, rng, remounted=True)
    models = simulate_sessions(truths, 30, NOISE, rng)
    result = calibrate(robot, models, remounted=True)
    assert result.converged and 0.7 < result.noise < 1.3
    assert [s.name for s in result.param.sessions] == ["s1", "s2", "s3"]
    bases = [_base(result, f"s{k + 1}") for k in range(3)]
    for k, truth in enumerate(truths):  # each session's own placement (relative to the first: what the arm
        # geometry cannot absorb) and its own markers
        moved = (bases[k] * bases[0].inverse()).inverse() * (truth.base * truths[0].base.inverse())
        assert np.linalg.norm(moved.translation) < 0.5e-3 and np.linalg.norm(pin.log3(moved.rotation)) < 0.2e-3
        assert held_out(robot, truth, result, 1, f"s{k + 1}") < NOISE_LEVEL
    assert not {u.name for u in result.identifiability.unidentifiable} & {
        f"session.s{k}.base.{c}" for k in (1, 2, 3) for c in ("x", "y", "z", "rx", "ry", "rz")
    }


@pytest.mark.parametrize("name, tool", ARMS)
def test_b_two_socket_fixture_at_six_placements(robots, name, tool):
    robot = robots(name, tool)
    rng = np.random.default_rng(2)
    truth = perturbed_truth(robot, rng)
    models = simulate_fixture(truth, two_socket_fixture(truth, rng, 0.05, 6), 20, NOISE, rng)
    assert [m.n_rows for m in models] == [40] * 6
    result = calibrate(robot, models, known_distances=[PointDistance("A", "B", 0.05)])
    assert result.converged and result.scale_observable and 0.7 < result.noise < 1.3
    # The geometry is at the noise level but for its scale, which a 50 mm artefact fixes to about 1e-4
    # (the sockets' places are known to ~3 um over 50 mm): up to 0.1 mm over ur10's reach. Over seeds 2, 5,
    # 7, 11, 13: ur10 11-63 um after a rigid fit, 7-22 um for panda and tiago; all at the noise level once
    # the scale is fitted too.
    assert held_out(robot, truth, result, scale=True) < NOISE_LEVEL
    assert held_out(robot, truth, result) < 2 * NOISE_LEVEL
    # The first placement's frame is the fixture's (a gauge), and each other placement's turn about the line
    # through the sockets is unseen: one component of its base held, the other five identified.
    unidentified = {u.name for u in result.identifiability.unidentifiable}
    assert {f"session.p1.base.{c}" for c in ("x", "y", "z", "rx", "ry", "rz")} <= unidentified
    for k in range(2, 7):
        assert sum(f"session.p{k}.base.{c}" in unidentified for c in ("x", "y", "z", "rx", "ry", "rz")) == 1
    distance = np.linalg.norm(result.param.point(result.phi, 0) - result.param.point(result.phi, 1))
    assert distance == pytest.approx(0.05, abs=2e-6)


def test_b_without_the_known_distance_the_scale_is_not_observable(robots):
    robot = robots("panda", "panda_link8")
    rng = np.random.default_rng(2)
    truth = perturbed_truth(robot, rng)
    models = simulate_fixture(truth, two_socket_fixture(truth, rng, 0.05, 6), 20, NOISE, rng)
    result = calibrate(robot, models)
    assert result.converged and not result.scale_observable
    lengths = result.param.length_mask()
    assert np.linalg.norm(result.phi[lengths]) == pytest.approx(np.linalg.norm(result.param.nominal[lengths]))


@pytest.mark.parametrize("name, tool", ARMS)
def test_c_ball_bar_and_three_reference_points(robots, name, tool):
    robot = robots(name, tool)
    rng = np.random.default_rng(3)
    truth = perturbed_truth(robot, rng)
    pivots = {f"P{k + 1}": p for k, p in enumerate(reachable_points(truth, 3, rng))}
    bar = simulate_ball_bar(truth, pivots, 30, 0.3, NOISE, rng)
    seats = simulate_reference_points(truth, pivots, 8, NOISE, rng)
    result = calibrate(robot, [bar, seats])
    assert result.converged and result.scale_observable and 0.7 < result.noise < 1.3
    assert held_out(robot, truth, result) < NOISE_LEVEL


@pytest.mark.parametrize("name, tool", ARMS)
def test_d_two_measured_frames_per_row(robots, name, tool):
    robot = robots(name, tool)
    rng = np.random.default_rng(4)
    truth = perturbed_truth(robot, rng)
    second = pin.SE3(pin.exp3(rng.uniform(-np.pi, np.pi, 3)), rng.uniform(-0.08, 0.08, 3))
    poses = simulate_frames(truth, 60, [truth.tool_placement, second], NOISE, NOISE / 0.1, rng)
    hidden = rng.random((60, 2)) < 0.15  # some frames not seen in some rows
    positions = np.where(hidden[:, :, None], np.nan, poses.positions)
    from dataclasses import replace

    result = calibrate(robot, replace(poses, positions=positions))
    assert result.converged and 0.7 < result.noise < 1.3
    assert result.param.n_frames == 2 and "tool2.rz" in result.param.names
    for k, placement in enumerate((truth.tool_placement, second)):
        error = result.param.tool_placement(result.phi, k).inverse() * placement
        assert np.linalg.norm(error.translation) < 1e-3  # the frames' places on the tool, up to what merges
    new = robot.random_joint_positions(200, np.random.default_rng(99), 0.05)
    from pincal.fit.result import predict_points

    predicted = predict_points(result.param, result.phi, new)[:, 0]  # frame 1's origin, measurement frame
    true = truth.measure_poses(new)[0]
    assert np.sqrt(np.mean(np.sum((predicted - true) ** 2, axis=1))) < NOISE_LEVEL
