r"""Compensation: the joint commands that make the calibrated robot reach given tool poses.

Controllers without a loadable model (UR, Franka, most FANUC and KUKA) move
by their nominal kinematics. To make such a robot go where it is told, send
it corrected commands:

* **joint targets** ``q`` (a program taught or computed on the nominal
  model): the command ``c`` such that the calibrated robot puts the tool
  where the nominal model puts it at ``q``,
  :math:`F_{cal}(c + e(c)) = F_{nom}(q)`;
* **pose targets** ``T`` (tool frame in the URDF root frame): the command
  with :math:`F_{cal}(c + e(c)) = T`, nearest to a seed.

Both are solved for the model angles :math:`\theta = c + e(c)` on
Pinocchio's calibrated chain model (:mod:`pincal.use.pose_solver`), then for the
commands by :func:`pincal.model.joint_correction.commands_for`. Revolute commands
are shifted by whole turns to the equivalent inside the joint limits nearest
the reference. A row is reached when the predicted residual at the final
command (recomputed from it) is within 1e-9 m and 1e-9 rad and the command
is inside the joint limits; other rows are reported with the reason.
"""

from __future__ import annotations

import numpy as np

from pincal.records import dataclass
from pincal.use.calibrated import CalibratedRobot
from pincal.use.path import path_commands
from pincal.model.joint_correction import commands_for
from pincal.use.pose_solver import (
    MAX_ITERATIONS,
    ORIENTATION_TOLERANCE,
    POSITION_TOLERANCE,
    Chain,
    Solution,
    pose_errors,
    solve,
)
from pincal.model.robot import Robot

#: Smallest singular value of the Jacobian [m/rad] below which an unreached row is called singular.
SINGULAR = 1e-3
#: Remaining error beyond this [m] / [rad] makes an unreached row "out of reach".
FAR = 1e-3


@dataclass(frozen=True, eq=False, repr=False)  # arrays: neither compared nor printed
class Compensation:
    """Commands for N targets, with what they correct and what remains.

    Rows not reached have NaN commands and a reason.

    Attributes:
        commands: (N, n) joint commands [rad] / [m], chain order.
        references: (N, n) what the controller would be sent without
            compensation: the joint targets, or for pose targets the nominal
            model's solution for the same pose (NaN where it has none).
        residual_position: (N,) predicted tool position error at the command [m] (calibrated model).
        residual_orientation: (N,) predicted orientation error at the command [rad].
        uncompensated_position: (N,) tool position error if the reference were sent instead [m].
        uncompensated_orientation: (N,) the same for the orientation [rad].
        reasons: Per row, None if reached, else why not.
    """

    commands: np.ndarray
    references: np.ndarray
    residual_position: np.ndarray
    residual_orientation: np.ndarray
    uncompensated_position: np.ndarray
    uncompensated_orientation: np.ndarray
    reasons: tuple[str | None, ...]

    @property
    def corrections(self) -> np.ndarray:
        """(N, n) command - reference [rad] / [m]."""
        return self.commands - self.references

    @property
    def reached(self) -> np.ndarray:
        """(N,) True where the command reaches the target."""
        return np.array([r is None for r in self.reasons], dtype=bool)

    @property
    def n_rows(self) -> int:
        return len(self.reasons)


def compensate(calibrated: CalibratedRobot, joint_targets: np.ndarray) -> Compensation:
    """Commands that make the calibrated robot put the tool where the nominal model puts it.

    Args:
        calibrated: The calibrated robot.
        joint_targets: (N, n) joint targets of the nominal model [rad] / [m], chain order.
    """
    robot = calibrated.robot
    targets = _rows(joint_targets, robot)
    chains = _Chains.of(calibrated)
    poses = chains.nominal.tool_poses(targets)
    commands, residuals, reasons = _commands_for_poses(chains, poses, calibrated.model_angles(targets), targets)
    outside = _limit_violations(robot, targets)
    reasons = [f"joint target outside the joint limits: {o}" if o else r for o, r in zip(outside, reasons)]
    uncompensated = pose_errors(chains.calibrated_poses(targets, checked=False), poses)
    return _compensation(commands, targets, residuals, uncompensated, reasons)


def solve_pose(
    calibrated: CalibratedRobot,
    poses: np.ndarray,
    seed: np.ndarray,
    frame: str = "base",
    continuity: bool = False,
) -> Compensation:
    """Commands that put the calibrated robot's tool frame at the given poses, nearest to the seeds.

    The references (what the correction is measured from) are the nominal
    model's solutions for the same poses, nearest to the calibrated commands.

    Args:
        calibrated: The calibrated robot.
        poses: (N, 4, 4) tool frame placements, in the URDF root frame
            (``frame="base"``) or in the measurement frame (``"measurement"``,
            through the calibrated base placement).
        seed: (N, n) one seed command per row, or (n,) one for all rows; with
            ``continuity`` the (n,) seed of the first row only, each further
            row starting from the previous reached row's command (a path).
        frame: ``"base"`` or ``"measurement"``.
        continuity: Seed each row with the previous row's command.
    """
    robot = calibrated.robot
    poses = _in_root(calibrated, _pose_rows(poses), frame)
    chains = _Chains.of(calibrated)
    if continuity:
        start = np.asarray(seed, dtype=float).reshape(robot.n_joints)
        commands, residuals, reasons, seeds = _path(chains, poses, start)
    else:
        seeds = np.broadcast_to(np.asarray(seed, dtype=float), (len(poses), robot.n_joints)).copy()
        commands, residuals, reasons = _commands_for_poses(chains, poses, calibrated.model_angles(seeds), seeds)
    reached = np.array([r is None for r in reasons], dtype=bool)
    references = _nominal_commands(chains, poses, np.where(reached[:, None], commands, seeds))
    known = np.isfinite(references).all(axis=1)
    uncompensated = np.full((len(poses), 2), np.nan)
    if known.any():
        uncompensated[known] = pose_errors(chains.calibrated_poses(references[known], checked=False), poses[known])
    return _compensation(commands, references, residuals, uncompensated, reasons)


@dataclass(frozen=True, eq=False)
class _Chains:
    """The calibrated and the nominal chain of one compensation, each with its Pinocchio data."""

    calibrated_robot: CalibratedRobot
    calibrated: Chain
    nominal: Chain

    @classmethod
    def of(cls, calibrated: CalibratedRobot) -> "_Chains":
        robot = calibrated.robot
        return cls(calibrated, Chain.of(robot, calibrated.chain_model()), Chain.of(robot, robot.chain_model))

    def calibrated_poses(self, commands: np.ndarray, checked: bool = True) -> np.ndarray:
        """(N, 4, 4) the calibrated tool frame at (N, n) commands (joint correction applied).

        ``checked``: by Pinocchio row by row, independently of the solver's
        kinematics (the commands' residuals); else every row at once in numpy.
        """
        angles = self.calibrated_robot.model_angles(commands)
        return self.calibrated.poses(angles) if checked else self.calibrated.tool_poses(angles)


def _path(chains: _Chains, poses: np.ndarray, start: np.ndarray, block: int | None = None):
    """Each row seeded with the command of the last reached row before it (the first with ``start``).

    Solved in blocks and sweeps (:mod:`pincal.use.path`); ``block=1`` is the
    row-by-row solve. Returns the commands, residuals, reasons and the seed of each row.
    """
    redundant = chains.calibrated.robot.n_joints > 6

    def solve(rows, seeds):
        commands, residuals, reasons, jacobians = _commands_for_poses(
            chains, poses[rows], chains.calibrated_robot.model_angles(seeds), seeds, with_jacobians=True)
        return commands, residuals, reasons, _null_projectors(jacobians) if redundant else None

    return path_commands(solve, len(poses), start, redundant, block)


def _null_projectors(jacobians: np.ndarray) -> np.ndarray:
    """(m, n, n) the projectors on the null space of (m, 6, n) Jacobians: how a nearest solution moves with its
    reference (to first order, along the self-motion)."""
    transposed = np.swapaxes(jacobians, 1, 2)
    row_space = transposed @ np.linalg.solve(jacobians @ transposed, jacobians)
    return np.eye(jacobians.shape[2]) - row_space


def _compensation(commands, references, residuals, uncompensated, reasons) -> Compensation:
    reasons = tuple(reasons)
    commands = commands.copy()
    commands[[r is not None for r in reasons]] = np.nan
    return Compensation(
        commands=commands,
        references=references,
        residual_position=residuals[:, 0],
        residual_orientation=residuals[:, 1],
        uncompensated_position=uncompensated[:, 0],
        uncompensated_orientation=uncompensated[:, 1],
        reasons=reasons,
    )


def _commands_for_poses(chains: _Chains, poses: np.ndarray, seeds: np.ndarray, references: np.ndarray,
                        with_jacobians: bool = False):
    """Commands, (N, 2) predicted residuals and per-row reasons (None: reached) for target poses.

    ``seeds`` are model angles to start from; ``references`` the commands the
    solution should be nearest to (redundant chains). ``with_jacobians``: also
    the (N, 6, n) frame Jacobians at the solutions.
    """
    calibrated = chains.calibrated_robot
    robot = calibrated.robot
    solution = solve(chains.calibrated, poses, seeds, calibrated.model_angles(references))
    commands = commands_for(calibrated.correction, solution.angles)
    wrapped = _wrap_into_limits(robot, commands.commands, references)
    residuals = pose_errors(chains.calibrated_poses(wrapped), poses)
    fine = (solution.converged & commands.converged & _inside_limits(robot, wrapped)
            & (residuals[:, 0] <= POSITION_TOLERANCE) & (residuals[:, 1] <= ORIENTATION_TOLERANCE))
    reasons = [
        None if fine[i] else _reason(robot, solution, commands.converged[i], commands.residual[i], wrapped[i],
                                     residuals[i], i)
        for i in range(len(poses))
    ]
    if with_jacobians:
        return wrapped, residuals, reasons, solution.jacobians
    return wrapped, residuals, reasons


def _reason(robot: Robot, solution: Solution, command_converged, command_residual, command, residual, i) -> str | None:
    """Why row ``i`` is not reached, or None."""
    if not solution.converged[i]:
        where = f"{solution.position_error[i] * 1e3:.6g} mm and {solution.orientation_error[i] * 1e3:.6g} mrad off"
        if max(solution.position_error[i], solution.orientation_error[i]) > FAR:
            return f"out of reach: the closest pose found is {where}"
        if solution.smallest_singular_value[i] < SINGULAR:
            return (f"singular configuration: {where} after {solution.iterations[i]} iterations "
                    f"(smallest singular value of the Jacobian {solution.smallest_singular_value[i]:.3g})")
        return f"not reached in {MAX_ITERATIONS} iterations: {where}"
    if not command_converged:
        return f"the joint correction does not converge (|c + e(c) - theta| = {command_residual:.3g})"
    outside = _limit_violations(robot, command[None])[0]
    if outside:
        return f"the command is outside the joint limits: {outside}"
    if residual[0] > POSITION_TOLERANCE or residual[1] > ORIENTATION_TOLERANCE:
        return f"predicted residual {residual[0]:.3g} m, {residual[1]:.3g} rad above the tolerance"
    return None


def _nominal_commands(chains: _Chains, poses: np.ndarray, start: np.ndarray) -> np.ndarray:
    """What the nominal model would command for ``poses``: its solution nearest ``start`` (NaN where none)."""
    solution = solve(chains.nominal, poses, start, start)
    angles = _wrap_into_limits(chains.nominal.robot, solution.angles, start)
    angles[~solution.converged] = np.nan
    return angles


def _wrap_into_limits(robot: Robot, commands: np.ndarray, references: np.ndarray) -> np.ndarray:
    """Revolute commands shifted by whole turns (the same pose): the equivalent inside the limits nearest the reference.

    Where no equivalent is inside the limits, the one nearest the reference
    (the row is then reported outside the limits). Continuous joints take the
    equivalent nearest the reference.
    """
    out = np.array(commands, dtype=float, copy=True)
    turns = 2 * np.pi * np.arange(-3, 4)[:, None]
    for k, joint in enumerate(robot.chain):
        if joint.prismatic:
            continue
        candidates = out[None, :, k] + turns  # (7, N)
        distance = np.abs(candidates - references[None, :, k])
        inside = (candidates >= joint.lower) & (candidates <= joint.upper)
        distance_inside = np.where(inside, distance, np.inf)
        best = np.where(inside.any(axis=0), np.argmin(distance_inside, axis=0), np.argmin(distance, axis=0))
        chosen = candidates[best, np.arange(len(out))]
        out[:, k] = np.where(np.isfinite(chosen), chosen, out[:, k])
    return out


def _inside_limits(robot: Robot, commands: np.ndarray) -> np.ndarray:
    """(N,) True where every joint of the row is inside its limits."""
    lower = np.array([j.lower for j in robot.chain])
    upper = np.array([j.upper for j in robot.chain])
    return np.all((commands >= lower) & (commands <= upper), axis=1)


def _limit_violations(robot: Robot, commands: np.ndarray) -> list[str]:
    """Per row, '' if inside every joint limit, else which joints are outside and by how much."""
    commands = np.atleast_2d(commands)
    inside = _inside_limits(robot, commands)
    out = []
    for row, fine in zip(commands, inside):
        if fine:
            out.append("")
            continue
        bad = [
            f"'{j.name}' = {v:.6g} {j.unit}, limits [{j.lower:.6g}, {j.upper:.6g}]"
            for j, v in zip(robot.chain, row)
            if not (j.lower <= v <= j.upper)
        ]
        out.append("; ".join(bad))
    return out


def _rows(joint_targets: np.ndarray, robot: Robot) -> np.ndarray:
    targets = np.atleast_2d(np.asarray(joint_targets, dtype=float))
    if targets.ndim != 2 or targets.shape[1] != robot.n_joints:
        raise ValueError(f"joint targets must be (N, {robot.n_joints}), got {np.shape(joint_targets)}")
    return targets


def _pose_rows(poses: np.ndarray) -> np.ndarray:
    poses = np.asarray(poses, dtype=float)
    if poses.ndim == 2:
        poses = poses[None]
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise ValueError(f"poses must be (N, 4, 4) homogeneous matrices, got {poses.shape}")
    return poses


def _in_root(calibrated: CalibratedRobot, poses: np.ndarray, frame: str) -> np.ndarray:
    if frame == "base":
        return poses
    if frame == "measurement":
        return calibrated.calibrated.base_placement.inverse().homogeneous @ poses
    raise ValueError(f"frame must be 'base' or 'measurement', not {frame!r}")


def poses_from_xyz_quaternion(positions: np.ndarray, quaternions: np.ndarray) -> np.ndarray:
    """(N, 4, 4) placements from (N, 3) positions [m] and (N, 4) unit quaternions (x, y, z, w)."""
    x, y, z, w = np.asarray(quaternions, dtype=float).T
    out = np.zeros((len(x), 4, 4))
    out[:, 0] = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w), positions[:, 0]], axis=1)
    out[:, 1] = np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w), positions[:, 1]], axis=1)
    out[:, 2] = np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y), positions[:, 2]], axis=1)
    out[:, 3, 3] = 1.0
    return out
