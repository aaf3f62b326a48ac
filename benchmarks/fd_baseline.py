"""A plain finite-difference Levenberg-Marquardt calibration, the way FIGAROH fits.

Six error parameters per joint (a rigid correction of every joint placement),
plus the base (6) and the tool (3 per marker, or 6 for poses), fitted by
scipy's ``least_squares`` with numeric Jacobians and no prior, from the same
closed-form start as pincal; the model is evaluated by Pinocchio one
configuration at a time. It is the reference pincal is compared with in the
benchmarks; it is not part of the package. Two ways of evaluating the model:

- lean (default): the reduced chain model, one ``framesForwardKinematics``
  per row, ``M_k exp6(delta_k)``, columns scaled by the Jacobian
  (``x_scale="jac"``): the fastest finite-difference fit we could write;
- ``as_figaroh=True``: as FIGAROH 1.0.2's ``calc_updated_fkm`` and
  ``BaseCalibration`` do it: the full model, ``framesForwardKinematics`` and
  ``updateFramePlacements`` per row, the root-to-tool transform, base and
  marker frames composed as SE3 with roll-pitch-yaw angles,
  ``M_k SE3(exp3(r_k), p_k)``, and ``least_squares(method="lm")`` with its
  default scaling.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.optimize import least_squares

from pincal.model.parametrisation import parametrise
from pincal.fit.registration import initial_parameters


@dataclass(frozen=True)
class BaselineFit:
    """A fitted baseline: evaluate it on any rows of the same instrument."""

    robot: object
    x: np.ndarray
    tool_kind: str
    n_markers: int
    nfev: int  # model evaluations, finite differences included
    as_figaroh: bool = False

    def position_errors(self, measurements) -> np.ndarray:
        """(R, 3) measured - predicted positions [m] of the measurement set."""
        return _position_errors(self, self.x, measurements)


def fit_baseline(robot, measurements, lever: float = 0.1, as_figaroh: bool = False) -> BaselineFit:
    """Fit the 6-per-joint model to one measurement set (positions or poses)."""
    n_markers = getattr(measurements, "n_markers", 1)
    param = parametrise(robot, n_markers, measurements.tool_kind)
    _, start = initial_parameters(param, (measurements,))
    base = start[param.base_slice].copy()
    if as_figaroh:
        base[3:] = pin.rpy.matrixToRpy(pin.exp3(base[3:]))
    n = robot.n_joints
    x0 = np.concatenate([np.zeros(6 * n), base, start[param.tool_slice], start[param.frame_slice]])
    fit = BaselineFit(robot, x0, measurements.tool_kind, n_markers, 0, as_figaroh)
    scaling = {} if as_figaroh else {"x_scale": "jac"}
    calls = []  # scipy's nfev leaves out the finite-difference evaluations of method "lm"

    def residual(x: np.ndarray) -> np.ndarray:
        calls.append(None)
        return _residual(fit, x, measurements, lever)

    solution = least_squares(residual, x0, method="lm", **scaling)
    return BaselineFit(robot, solution.x, measurements.tool_kind, n_markers, len(calls), as_figaroh)


def _placements(fit: BaselineFit, x: np.ndarray, nominal: list[pin.SE3]) -> list[pin.SE3]:
    if fit.as_figaroh:
        return [m * pin.SE3(pin.exp3(x[6 * k + 3 : 6 * k + 6]), x[6 * k : 6 * k + 3]) for k, m in enumerate(nominal)]
    return [m * pin.exp6(pin.Motion(x[6 * k : 6 * k + 6])) for k, m in enumerate(nominal)]


def _split(fit: BaselineFit, x: np.ndarray):
    n = fit.robot.n_joints
    base_vector, tool_vector = x[6 * n : 6 * n + 6], x[6 * n + 6 :]
    rotation = pin.rpy.rpyToMatrix(base_vector[3:]) if fit.as_figaroh else pin.exp3(base_vector[3:])
    return pin.SE3(rotation, base_vector[:3]), tool_vector


def _tool_frames(fit: BaselineFit, x: np.ndarray, joint_positions: np.ndarray):
    """Tool frames and marker points in the measurement frame, by Pinocchio one configuration at a time.

    Returns:
        (N, 3, 3) tool frame rotations and (N, K, 3) marker points [m].
    """
    if fit.as_figaroh:
        return _tool_frames_as_figaroh(fit, x, joint_positions)
    model = pin.Model(fit.robot.chain_model)
    for joint, placement in zip(fit.robot.chain, _placements(fit, x, fit.robot.nominal_placements())):
        model.jointPlacements[joint.index] = placement
    data, frame = model.createData(), fit.robot.tool_frame_id
    rotations, origins = np.empty((len(joint_positions), 3, 3)), np.empty((len(joint_positions), 3))
    for i, q in enumerate(fit.robot.configuration(joint_positions)):
        pin.framesForwardKinematics(model, data, q)
        rotations[i], origins[i] = data.oMf[frame].rotation, data.oMf[frame].translation
    base, _ = _split(fit, x)
    in_root = np.einsum("nij,kj->nki", rotations, _tool_points(fit, x)) + origins[:, None, :]
    return np.einsum("ij,njk->nik", base.rotation, rotations), in_root @ base.rotation.T + base.translation


def _tool_frames_as_figaroh(fit: BaselineFit, x: np.ndarray, joint_positions: np.ndarray):
    """As FIGAROH's ``calc_updated_fkm``: the full model and, per row, forward kinematics, frame
    placements, the root-to-tool transform, and each marker's SE3 composed with the base, read
    back as translation and roll-pitch-yaw."""
    robot = fit.robot
    model = pin.Model(robot.model)
    ids = [model.getJointId(j.name) for j in robot.chain]
    for index, placement in zip(ids, _placements(fit, x, [robot.model.jointPlacements[i] for i in ids])):
        model.jointPlacements[index] = placement
    data, tool = model.createData(), model.getFrameId(robot.chain_model.frames[robot.tool_frame_id].name)
    base, _ = _split(fit, x)
    markers = [pin.SE3(np.eye(3), p) for p in _tool_points(fit, x)]
    rotations, points = np.empty((len(joint_positions), 3, 3)), np.empty((len(joint_positions), len(markers), 3))
    for i, q in enumerate(robot.full_configuration(joint_positions)):
        pin.framesForwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        world_to_tool = base * data.oMf[0].actInv(data.oMf[tool])
        rotations[i] = world_to_tool.rotation
        for k, marker in enumerate(markers):
            located = world_to_tool * marker
            measure = located.translation.tolist() + pin.rpy.matrixToRpy(located.rotation).tolist()
            points[i, k] = measure[:3]
    return rotations, points


def _tool_points(fit: BaselineFit, x: np.ndarray) -> np.ndarray:
    _, tool = _split(fit, x)
    return tool[:3][None, :] if fit.tool_kind == "pose" else tool.reshape(-1, 3)


def _position_errors(fit: BaselineFit, x: np.ndarray, measurements) -> np.ndarray:
    _, predicted = _tool_frames(fit, x, measurements.joint_positions)
    if fit.tool_kind == "pose":
        return measurements.positions - predicted[:, 0]
    errors = measurements.points - predicted
    return errors[measurements.seen]


def _residual(fit: BaselineFit, x: np.ndarray, measurements, lever: float) -> np.ndarray:
    if fit.tool_kind != "pose":
        return _position_errors(fit, x, measurements).reshape(-1)
    _, tool = _split(fit, x)
    rotations, points = _tool_frames(fit, x, measurements.joint_positions)
    position = (measurements.positions - points[:, 0]).reshape(-1)
    predicted = rotations @ pin.exp3(tool[3:])
    orientation = np.array([pin.log3(p.T @ m) for p, m in zip(predicted, measurements.rotations)])
    return np.concatenate([position, lever * orientation.reshape(-1)])
