"""A plain finite-difference Levenberg-Marquardt calibration, the way FIGAROH fits.

Six error parameters per joint (a rigid correction of every joint placement,
``M_k exp6(delta_k)``), plus the base (6) and the tool (3 per marker, or 6
for poses), fitted by scipy's ``least_squares`` with numeric Jacobians and no
prior; the model is evaluated by Pinocchio one configuration at a time. It is the reference pincal is compared with in the benchmarks; it is
not part of the package.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.optimize import least_squares

from pincal.parametrisation import parametrise
from pincal.registration import initial_parameters


@dataclass(frozen=True)
class BaselineFit:
    """A fitted baseline: evaluate it on any rows of the same instrument."""

    robot: object
    x: np.ndarray
    tool_kind: str
    n_markers: int
    nfev: int

    def position_errors(self, measurements) -> np.ndarray:
        """(R, 3) measured - predicted positions [m] of the measurement set."""
        return _position_errors(self, self.x, measurements)


def fit_baseline(robot, measurements, lever: float = 0.1) -> BaselineFit:
    """Fit the 6-per-joint model to one measurement set (positions or poses)."""
    n_markers = getattr(measurements, "n_markers", 1)
    param = parametrise(robot, n_markers, measurements.tool_kind)
    _, start = initial_parameters(param, (measurements,))
    n = robot.n_joints
    x0 = np.concatenate([np.zeros(6 * n), start[param.base_slice], start[param.tool_slice], start[param.frame_slice]])
    fit = BaselineFit(robot, x0, measurements.tool_kind, n_markers, 0)
    solution = least_squares(lambda x: _residual(fit, x, measurements, lever), x0, method="lm", x_scale="jac")
    return BaselineFit(robot, solution.x, measurements.tool_kind, n_markers, solution.nfev)


def _placements(fit: BaselineFit, x: np.ndarray) -> list[pin.SE3]:
    nominal = fit.robot.nominal_placements()
    return [m * pin.exp6(pin.Motion(x[6 * k : 6 * k + 6])) for k, m in enumerate(nominal)]


def _split(fit: BaselineFit, x: np.ndarray):
    n = fit.robot.n_joints
    base_vector, tool_vector = x[6 * n : 6 * n + 6], x[6 * n + 6 :]
    base = pin.SE3(pin.exp3(base_vector[3:]), base_vector[:3])
    return base, tool_vector


def _frames(fit: BaselineFit, x: np.ndarray, joint_positions: np.ndarray):
    """Tool frames by Pinocchio, one configuration at a time (as FIGAROH evaluates its model)."""
    model = pin.Model(fit.robot.chain_model)
    for joint, placement in zip(fit.robot.chain, _placements(fit, x)):
        model.jointPlacements[joint.index] = placement
    data, frame = model.createData(), fit.robot.tool_frame_id
    rotations, origins = np.empty((len(joint_positions), 3, 3)), np.empty((len(joint_positions), 3))
    for i, q in enumerate(fit.robot.configuration(joint_positions)):
        pin.framesForwardKinematics(model, data, q)
        rotations[i], origins[i] = data.oMf[frame].rotation, data.oMf[frame].translation
    return rotations, origins


def _predicted_points(fit: BaselineFit, x: np.ndarray, joint_positions: np.ndarray) -> np.ndarray:
    base, tool = _split(fit, x)
    rotations, origins = _frames(fit, x, joint_positions)
    points = tool[:3][None, :] if fit.tool_kind == "pose" else tool.reshape(-1, 3)
    in_root = np.einsum("nij,kj->nki", rotations, points) + origins[:, None, :]
    return in_root @ base.rotation.T + base.translation


def _position_errors(fit: BaselineFit, x: np.ndarray, measurements) -> np.ndarray:
    predicted = _predicted_points(fit, x, measurements.joint_positions)
    if fit.tool_kind == "pose":
        return measurements.positions - predicted[:, 0]
    errors = measurements.points - predicted
    return errors[measurements.seen]


def _residual(fit: BaselineFit, x: np.ndarray, measurements, lever: float) -> np.ndarray:
    position = _position_errors(fit, x, measurements).reshape(-1)
    if fit.tool_kind != "pose":
        return position
    base, tool = _split(fit, x)
    rotations, _ = _frames(fit, x, measurements.joint_positions)
    predicted = np.einsum("ij,njk->nik", base.rotation, rotations @ pin.exp3(tool[3:]))
    orientation = np.array([pin.log3(p.T @ m) for p, m in zip(predicted, measurements.rotations)])
    return np.concatenate([position, lever * orientation.reshape(-1)])
