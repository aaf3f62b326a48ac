"""The fast ways of compensating equal the slow ones: numpy kinematics against Pinocchio, path sweeps against row by row.

The iterations of the pose solver run on every row at once in numpy; what
is reported is recomputed by Pinocchio. A path (``--seed-from previous``)
is solved in blocks and sweeps with predicted seeds; row by row (block 1)
is the definition it must reproduce.
"""

from __future__ import annotations

import numpy as np
import pytest

from pincal.use.compensation import _Chains, _path, solve_pose
from pincal.use.path import SEED_TOLERANCE, last_reached
from pincal.use.pose_solver import FEW_ROWS, Chain

assert FEW_ROWS < 40  # the kinematics tests below run numpy's path

from test_compensation import true_robot, true_tool_poses

ARMS = [("ur10", "tool0"), ("panda", "panda_link8"), ("tiago", "arm_tool_link"), ("kinova", "j2s6s200_end_effector")]


@pytest.mark.parametrize("name, tool", ARMS, ids=[a for a, _ in ARMS])
def test_numpy_kinematics_are_pinocchio_s(robots, name, tool):
    calibrated = true_robot(robots, name, tool)
    chain = Chain.of(calibrated.robot, calibrated.chain_model())
    angles = calibrated.robot.random_joint_positions(40, np.random.default_rng(0), 0.0)  # above FEW_ROWS: numpy
    for ours, theirs in zip(chain.kinematics(angles), chain.pinocchio_kinematics(angles)):
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-14)
    np.testing.assert_allclose(chain.tool_poses(angles), chain.poses(angles), rtol=0, atol=1e-14)


def test_numpy_kinematics_with_prismatic_and_continuous_joints(prismatic_arm):
    chain = Chain.of(prismatic_arm, prismatic_arm.chain_model)
    angles = prismatic_arm.random_joint_positions(40, np.random.default_rng(1), 0.0)  # above FEW_ROWS: numpy
    for ours, theirs in zip(chain.kinematics(angles), chain.pinocchio_kinematics(angles)):
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-14)
    np.testing.assert_allclose(chain.tool_poses(angles), chain.poses(angles), rtol=0, atol=1e-14)


#: Regular configurations (away from singularities) the test paths swing about.
CENTRES = {"ur10": [0.1, -1.2, 1.4, -1.5, 1.2, 0.3], "panda": [0.1, -0.5, 0.2, -2.0, 0.1, 1.6, 0.8]}


def _smooth_path(robot, rows: int) -> np.ndarray:
    phase = np.linspace(0.0, np.pi, rows)[:, None] + np.arange(robot.n_joints)
    return np.array(CENTRES[robot.source]) + 0.3 * np.sin(phase)


@pytest.mark.parametrize("name, tool, rows, tolerance", [("ur10", "tool0", 150, 1e-10),
                                                        ("panda", "panda_link8", 60, 60 * SEED_TOLERANCE)],
                         ids=["ur10", "panda"])
def test_path_sweeps_are_the_row_by_row_solve(robots, name, tool, rows, tolerance):
    """Blocks and sweeps give the row-by-row commands: exactly on a non-redundant arm; on a redundant one to the
    seed tolerance carried along the self-motion (a seed within 1e-8 of the previous command moves the nearest
    solution by as much, and the next row carries it on: at most rows x 1e-8)."""
    calibrated = true_robot(robots, name, tool, seed=5)
    path = _smooth_path(calibrated.robot, rows)
    poses = true_tool_poses(calibrated, path)
    chains = _Chains.of(calibrated)
    start = path[0] + 0.01
    fast, fast_residuals, fast_reasons, seeds = _path(chains, poses, start)
    slow, _, slow_reasons, _ = _path(chains, poses, start, block=1)
    assert all(r is None for r in fast_reasons) and all(r is None for r in slow_reasons)
    np.testing.assert_allclose(fast, slow, rtol=0, atol=tolerance)
    # every row was solved from the previous row's final command, to the seed tolerance
    assert np.max(np.abs(seeds - last_reached(fast, fast_reasons, start))) <= SEED_TOLERANCE
    assert fast_residuals.max() <= 1e-9
    if calibrated.robot.n_joints == 6:
        np.testing.assert_allclose(fast, path, atol=1e-7)


def test_a_path_with_an_unreachable_row_goes_on_from_the_last_reached(robots):
    calibrated = true_robot(robots, "panda", "panda_link8", seed=6)
    path = _smooth_path(calibrated.robot, 80)
    poses = true_tool_poses(calibrated, path)
    poses[30, :3, 3] += 5.0  # 5 m away: out of reach
    result = solve_pose(calibrated, poses, path[0], continuity=True)
    assert not result.reached[30] and result.reached.sum() == 79
    assert "out of reach" in result.reasons[30]
    chains = _Chains.of(calibrated)
    slow, _, _, _ = _path(chains, poses, path[0], block=1)
    np.testing.assert_allclose(result.commands[result.reached], slow[result.reached], rtol=0, atol=1e-7)
