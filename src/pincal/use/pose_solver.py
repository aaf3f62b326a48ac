r"""Joint angles that put a chain's tool frame at given poses: damped Gauss-Newton on Pinocchio's frame Jacobian.

For each row, find model angles :math:`\theta` with :math:`F(\theta) = T^*`,
``F`` the tool frame placement of a Pinocchio chain model (calibrated or
nominal). The error is ``e = [p* - p, log3(R* R^T)]`` in the root frame,
whose derivative is the ``LOCAL_WORLD_ALIGNED`` frame Jacobian ``J`` (to
first order; the orientation error's own Jacobian tends to the identity as
``e`` vanishes, so convergence stays quadratic). Each step is the
minimum-norm solution of ``(J J^T + lambda I) y = e, step = J^T y``
(Levenberg-Marquardt): ``lambda = 0`` while steps lower the row's error,
raised tenfold when one does not (the step is then taken back). Every row
is solved at once: one Pinocchio call per row per iteration, the algebra
batched in numpy.

On a redundant chain (more than 6 joints) the solution is then moved along
its self-motion to the one nearest a reference configuration (gradient
projection, :func:`_nearest`).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.model.kinematics import chain_state
from pincal.model.robot import Robot
from pincal.transforms import log3_rows

#: A row is solved when its tool position error is within this [m] ...
POSITION_TOLERANCE = 1e-9
#: ... and its orientation error within this [rad].
ORIENTATION_TOLERANCE = 1e-9
#: Rows iterate to this fraction of the tolerances, so that what is reported lies well inside them.
SOLVER_MARGIN = 1e-2
#: Damped Gauss-Newton iterations before a row is given up.
MAX_ITERATIONS = 200
#: Largest joint step of one iteration [rad] / [m]: far seeds move in steps, not jumps.
MAX_STEP = 0.5
#: Metres that one radian of orientation error weighs in the steps.
LEVER = 1.0
#: A row whose cost falls by less than this fraction in STALL_ITERATIONS iterations is given up.
STALL_DECREASE = 1e-3
STALL_ITERATIONS = 20
#: Null-space distance to the reference [rad] under which a redundant row counts as nearest.
NULL_TOLERANCE = 1e-9
#: Self-motion steps toward the reference on a redundant chain.
MAX_NEAREST_STEPS = 30
#: Below this many rows the kinematics go row by row through Pinocchio (a fixed cost of some 0.3 ms per call
#: in numpy against about 8 us per row).
FEW_ROWS = 32
_FLOOR = (SOLVER_MARGIN * POSITION_TOLERANCE) ** 2  # cost changes below this are rounding, not failure
_WEIGHTS = np.array([1.0, 1.0, 1.0, LEVER, LEVER, LEVER])


@dataclass(frozen=True, eq=False)
class Chain:
    """A chain model to solve on, with the Pinocchio data it evaluates in.

    Attributes:
        robot: The robot (chain joint types, tool frame).
        model: A chain model of ``robot`` (``robot.chain_model`` or a calibrated copy).
        data: Its data (one per Chain: a Chain is not shared between threads).
    """

    robot: Robot
    model: pin.Model
    data: pin.Data

    @classmethod
    def of(cls, robot: Robot, model: pin.Model) -> "Chain":
        return cls(robot, model, model.createData())

    def kinematics(self, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tool rotations (N, 3, 3), positions (N, 3) [m] and frame Jacobians (N, 6, n), ``LOCAL_WORLD_ALIGNED``.

        Every row at once on the chain model's joint placements
        (:func:`pincal.model.kinematics.chain_state`): the iterations' kinematics.
        What is reported (residuals at the commands) is recomputed by
        Pinocchio in :meth:`poses`, and :meth:`pinocchio_kinematics` is the
        same as this row by row, which the tests hold it to.
        """
        angles = np.atleast_2d(angles)
        if len(angles) < FEW_ROWS:  # the last few rows still iterating: numpy's per-call cost exceeds Pinocchio's
            return self.pinocchio_kinematics(angles)
        robot = self.robot
        state = chain_state(robot, self._placements, angles)
        rotations, positions = self._tool_frame(state)
        jacobians = np.zeros((state.n_rows, 6, len(robot.chain)))
        for k, joint in enumerate(robot.chain):
            axis = state.rotate(k, joint.axis[None])[0]  # (3, N), in the root frame
            if joint.prismatic:
                jacobians[:, :3, k] = axis.T
            else:
                jacobians[:, :3, k] = np.cross(axis.T, (positions - state.origins[k]).T)
                jacobians[:, 3:, k] = axis.T
        return rotations.transpose(2, 1, 0), positions.T, jacobians

    def _tool_frame(self, state) -> tuple[np.ndarray, np.ndarray]:
        """(3, 3, N) the tool's axes and (3, N) its origin in the root frame, from a chain state."""
        tool, last = self.robot.tool_in_last_joint, len(self.robot.chain) - 1
        return state.rotate(last, tool.rotation.T), state.transform(last, tool.translation[None])[0]

    @cached_property
    def _placements(self) -> list[pin.SE3]:
        return [self.model.jointPlacements[j.index] for j in self.robot.chain]

    def pinocchio_kinematics(self, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`kinematics` by Pinocchio, row by row."""
        model, data, frame = self.model, self.data, self.robot.tool_frame_id
        configurations = self.robot.configuration(angles)
        n_rows = len(configurations)
        rotations, positions = np.empty((n_rows, 3, 3)), np.empty((n_rows, 3))
        jacobians = np.empty((n_rows, 6, model.nv))
        for i, q in enumerate(configurations):
            pin.computeJointJacobians(model, data, q)
            placement = pin.updateFramePlacement(model, data, frame)
            rotations[i], positions[i] = placement.rotation, placement.translation
            jacobians[i] = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        return rotations, positions, jacobians

    def tool_poses(self, angles: np.ndarray) -> np.ndarray:
        """(N, 4, 4) tool frame placements in the root frame at (N, n) model angles, every row at once in numpy.

        What the targets are and how far the uncompensated robot lands from
        them; :meth:`poses` (Pinocchio, row by row) is the same, which the
        tests hold it to, and checks the commands' residuals.
        """
        angles = np.atleast_2d(angles)
        if len(angles) < FEW_ROWS:
            return self.poses(angles)
        rotations, positions = self._tool_frame(chain_state(self.robot, self._placements, angles))
        out = np.zeros((len(angles), 4, 4))
        out[:, :3, :3] = rotations.transpose(2, 1, 0)
        out[:, :3, 3] = positions.T
        out[:, 3, 3] = 1.0
        return out

    def poses(self, angles: np.ndarray) -> np.ndarray:
        """(N, 4, 4) tool frame placements in the root frame at (N, n) model angles (Pinocchio, row by row)."""
        model, data, frame = self.model, self.data, self.robot.tool_frame_id
        configurations = self.robot.configuration(angles)
        out = np.empty((len(configurations), 4, 4))
        for i, q in enumerate(configurations):
            pin.forwardKinematics(model, data, q)
            out[i] = pin.updateFramePlacement(model, data, frame).homogeneous
        return out


@dataclass(frozen=True, eq=False, repr=False)  # arrays: neither compared nor printed
class Solution:
    """Model angles for target poses, and how well they reach them.

    Attributes:
        angles: (N, n) model angles [rad] / [m].
        converged: (N,) True where the pose is reached to the tolerances.
        position_error: (N,) remaining tool position error [m].
        orientation_error: (N,) remaining orientation error [rad].
        smallest_singular_value: (N,) of the weighted Jacobian at unconverged rows (inf at converged ones).
        iterations: (N,) iterations taken.
        jacobians: (N, 6, n) frame Jacobians at the angles.
    """

    angles: np.ndarray
    converged: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray
    smallest_singular_value: np.ndarray
    iterations: np.ndarray
    jacobians: np.ndarray


def solve(chain: Chain, poses: np.ndarray, seeds: np.ndarray, references: np.ndarray) -> Solution:
    """Model angles with ``F(theta) = pose`` per row, from ``seeds``; on a redundant chain, the nearest ``references``.

    Args:
        chain: The chain model.
        poses: (N, 4, 4) target tool placements in the root frame.
        seeds: (N, n) model angles to start from.
        references: (N, n) model angles the solution should be nearest to (redundant chains).
    """
    solution = _reach(chain, poses, np.array(seeds, dtype=float, copy=True))
    if chain.robot.n_joints > 6:
        solution = _nearest(chain, poses, solution, references)
    return solution


def pose_errors(poses: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """(N, 2) position [m] and orientation [rad] error norms between two sets of (N, 4, 4) placements."""
    errors = _errors(poses[:, :3, :3], poses[:, :3, 3], targets)
    return np.stack([np.linalg.norm(errors[:, :3], axis=1), np.linalg.norm(errors[:, 3:], axis=1)], axis=1)


def _reach(chain: Chain, poses: np.ndarray, theta: np.ndarray, max_iterations: int = MAX_ITERATIONS) -> Solution:
    """Damped Gauss-Newton from ``theta`` (changed in place), every row at once."""
    n_rows = len(poses)
    rotations, positions, jacobians = chain.kinematics(theta)
    errors = _errors(rotations, positions, poses)
    cost = _cost(errors)
    damping = np.zeros(n_rows)
    iterations = np.zeros(n_rows, dtype=int)
    mark, since = cost.copy(), np.zeros(n_rows, dtype=int)  # cost STALL_ITERATIONS ago, and iterations since
    active = np.flatnonzero(~_within_tolerance(errors, SOLVER_MARGIN))
    for _ in range(max_iterations):
        if active.size == 0:
            break
        step, scale = _damped_step(jacobians[active] * _WEIGHTS[:, None], errors[active] * _WEIGHTS, damping[active])
        largest = np.max(np.abs(step), axis=1, keepdims=True)
        step *= np.minimum(1.0, MAX_STEP / np.maximum(largest, 1e-300))
        trial = theta[active] + step
        r_t, p_t, j_t = chain.kinematics(trial)
        e_t = _errors(r_t, p_t, poses[active])
        c_t = _cost(e_t)
        better = c_t <= cost[active] * (1.0 + 1e-9) + _FLOOR
        take = active[better]
        theta[take], jacobians[take], errors[take], cost[take] = trial[better], j_t[better], e_t[better], c_t[better]
        iterations[active] += 1
        damping[take] = np.where(damping[take] > 1e-12 * scale[better], damping[take] * 0.1, 0.0)
        refused = active[~better]
        damping[refused] = np.maximum(damping[refused] * 10.0, 1e-6 * scale[~better])
        active = active[~_within_tolerance(errors[active], SOLVER_MARGIN) & ~_stalled(cost, mark, since, active)]
    return _solution(theta, errors, jacobians, iterations)


def _stalled(cost: np.ndarray, mark: np.ndarray, since: np.ndarray, active: np.ndarray) -> np.ndarray:
    """(len(active),) rows whose cost fell by less than :data:`STALL_DECREASE` in :data:`STALL_ITERATIONS`.

    Such a row sits in a local minimum (a singularity, the edge of the
    workspace): iterating on would not reach the pose. Updates ``mark`` and
    ``since`` in place.
    """
    since[active] += 1
    due = active[since[active] >= STALL_ITERATIONS]
    stalled = cost[due] > (1.0 - STALL_DECREASE) * mark[due]
    mark[due], since[due] = cost[due], 0
    out = np.zeros(active.size, dtype=bool)
    out[np.isin(active, due[stalled])] = True
    return out


def _nearest(chain: Chain, poses: np.ndarray, solution: Solution, references: np.ndarray) -> Solution:
    """Move reached rows of a redundant chain along their self-motion to the solution nearest ``references``.

    Gradient projection: step by the null-space part of ``reference - theta``
    (tangent to the solutions at first order), restore the pose by
    :func:`_reach`, keep the step if the restored row is nearer; a refused
    step is halved. At the end ``theta - reference`` has no null-space part:
    the first-order condition of the nearest solution.
    """
    theta, jacobians = solution.angles.copy(), solution.jacobians.copy()
    length = np.ones(len(poses))
    active = np.flatnonzero(solution.converged)
    for _ in range(MAX_NEAREST_STEPS):
        gap = _null_part(jacobians[active], references[active] - theta[active])
        moving = (np.linalg.norm(gap, axis=1) > NULL_TOLERANCE) & (length[active] > 1e-6)
        active, gap = active[moving], gap[moving]
        if active.size == 0:
            break
        restored = _reach(chain, poses[active], theta[active] + length[active, None] * gap, 20)
        nearer = restored.converged & (
            np.linalg.norm(restored.angles - references[active], axis=1)
            < np.linalg.norm(theta[active] - references[active], axis=1)
        )
        take = active[nearer]
        theta[take], jacobians[take] = restored.angles[nearer], restored.jacobians[nearer]
        length[take] = np.minimum(1.0, 2.0 * length[take])
        length[active[~nearer]] *= 0.5
    rotations, positions, _ = chain.kinematics(theta)
    return _solution(theta, _errors(rotations, positions, poses), jacobians, solution.iterations)


def _solution(theta, errors, jacobians, iterations) -> Solution:
    converged = _within_tolerance(errors)
    return Solution(
        angles=theta,
        converged=converged,
        position_error=np.linalg.norm(errors[:, :3], axis=1),
        orientation_error=np.linalg.norm(errors[:, 3:], axis=1),
        smallest_singular_value=_smallest_singular_values(jacobians, ~converged),
        iterations=iterations,
        jacobians=jacobians,
    )


def _damped_step(jacobians: np.ndarray, errors: np.ndarray, damping: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, n) minimum-norm solutions of ``J step = e`` damped by ``damping``, and each row's scale of ``J J^T``.

    Solved in the smaller of task and joint space (one batched solve; an SVD
    per row costs ten times more). A relative 1e-14 of the scale keeps a
    singular row solvable without changing a regular one.
    """
    _, m, n = jacobians.shape
    transposed = np.swapaxes(jacobians, 1, 2)
    if n >= m:
        normal = jacobians @ transposed
        scale = np.trace(normal, axis1=1, axis2=2) / m
        normal += (damping + 1e-14 * scale)[:, None, None] * np.eye(m)
        return (transposed @ np.linalg.solve(normal, errors[..., None]))[..., 0], scale
    normal = transposed @ jacobians
    scale = np.trace(normal, axis1=1, axis2=2) / n
    normal += (damping + 1e-14 * scale)[:, None, None] * np.eye(n)
    return np.linalg.solve(normal, transposed @ errors[..., None])[..., 0], scale


def _null_part(jacobians: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """(N, n) the part of each (n,) vector in the null space of its (6, n) weighted Jacobian (n > 6)."""
    weighted = jacobians * _WEIGHTS[:, None]
    row_space, _ = _damped_step(weighted, (weighted @ vectors[..., None])[..., 0], np.zeros(len(vectors)))
    return vectors - row_space


def _smallest_singular_values(jacobians: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """(N,) smallest singular value of the weighted Jacobian at ``rows`` (inf elsewhere: not needed there)."""
    out = np.full(len(jacobians), np.inf)
    if rows.any():
        out[rows] = np.linalg.svd(jacobians[rows] * _WEIGHTS[:, None], compute_uv=False)[:, -1]
    return out


def _errors(rotations: np.ndarray, positions: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """(N, 6) ``[p* - p, log3(R* R^T)]`` in the root frame [m, rad]."""
    out = np.empty((len(poses), 6))
    out[:, :3] = poses[:, :3, 3] - positions
    out[:, 3:] = log3_rows(poses[:, :3, :3] @ np.swapaxes(rotations, 1, 2))
    return out


def _cost(errors: np.ndarray) -> np.ndarray:
    weighted = errors * _WEIGHTS
    return np.einsum("ni,ni->n", weighted, weighted)


def _within_tolerance(errors: np.ndarray, margin: float = 1.0) -> np.ndarray:
    """(N,) rows whose pose error is within ``margin`` times the tolerances."""
    position = np.einsum("ni,ni->n", errors[:, :3], errors[:, :3])
    orientation = np.einsum("ni,ni->n", errors[:, 3:], errors[:, 3:])
    return (position <= (margin * POSITION_TOLERANCE) ** 2) & (orientation <= (margin * ORIENTATION_TOLERANCE) ** 2)
