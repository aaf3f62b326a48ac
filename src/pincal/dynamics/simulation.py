"""Simulated truths and recordings for dynamic identification.

A *truth* is the URDF with every chain link's inertial moved within stated
tolerances, yet physically consistent by construction: each link's mass is
scaled, its centre of mass shifted, and its second moments about the
centre of mass (``S = 0.5 tr(I) 1 - I``, positive semidefinite exactly when
the triangle inequalities hold) have their principal values scaled and
their principal axes turned; ``I = tr(S) 1 - S`` then satisfies the
triangle inequalities whatever the draw. Each joint gets viscous and
Coulomb friction, rotor inertia and a torque offset, drawn as fractions of
its URDF effort limit.

A *recording* of a trajectory on the truth: joint torques by Pinocchio's
RNEA on the truth's bodies, plus the drive terms (the same smooth Coulomb
law the identification uses, ``f_c tanh(qd / v_c)``), plus Gaussian noise;
optionally a jittered clock (each step the nominal one times ``1 + U(-j,
j)``) and quantised position readings.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.dynamics.bodies import Body, inertia_from_parameters, standard_parameters
from pincal.dynamics.recording import Payload, TorqueRecording
from pincal.dynamics.regressor import DriveModel, TorqueRegressor
from pincal.dynamics.scales import gravity_torque_scale
from pincal.model.robot import Robot


@dataclass(frozen=True)
class Tolerances:
    """How far a truth's link inertials move: mass [relative], centre of mass [m], second moments
    [relative], principal axes [rad] (each drawn uniformly within +-)."""

    mass: float = 0.1
    com: float = 0.01
    moments: float = 0.2
    axes: float = 0.1


@dataclass(frozen=True)
class DriveTruth:
    """A truth's drive terms, as fractions of each joint's effort limit ``E`` [N m, N] (each times U(0.5, 1.5)):
    viscous ``E`` per rad/s, Coulomb, rotor inertia ``E`` kg m^2 per N m, and an offset in +-."""

    viscous: float = 0.01
    coulomb: float = 0.02
    rotor_inertia: float = 0.002
    offset: float = 0.005


@dataclass(frozen=True, eq=False)
class DynamicsTruth:
    """A simulated true robot.

    Attributes:
        robot: The nominal chain.
        regressor: The torque model its parameters are written for (no gears).
        links: Every perturbed link -> its inertia (about the link frame origin, link frame).
        theta: (p,) its parameters in ``regressor``'s columns.
        model: The chain model with the truth's bodies (for RNEA).
    """

    robot: Robot
    regressor: TorqueRegressor
    links: dict[str, pin.Inertia]
    theta: np.ndarray
    model: pin.Model

    def urdf_bytes(self) -> bytes:
        """The URDF with the truth's link inertials and joint ``<dynamics damping friction>``."""
        from pincal.dynamics.urdf_inertials import patch_inertials

        dynamics = {}
        for k, joint in enumerate(self.robot.chain):
            values = {c.kind: self.theta[i] for i, c in enumerate(self.regressor.columns) if c.drive == k}
            dynamics[joint.name] = (float(values.get("viscous", 0.0)), float(values.get("coulomb", 0.0)))
        return patch_inertials(self.robot.urdf, self.links, dynamics, "a simulated truth of pincal simulate (dynamics)")

    def parameters_document(self) -> dict:
        from pincal.dynamics.parameter_file import parameters_document

        return parameters_document(self.regressor, self.theta)


def perturbed_dynamics(robot: Robot, rng: np.random.Generator, tolerances: Tolerances = Tolerances(),
                       drives: DriveTruth = DriveTruth(), drive_model: DriveModel = DriveModel()) -> DynamicsTruth:
    """A physically consistent truth near the URDF (see the module's docstring)."""
    regressor = TorqueRegressor(robot, drives=drive_model)
    model = pin.Model(robot.chain_model)
    links: dict[str, pin.Inertia] = {}
    theta = np.zeros(regressor.n_parameters)
    for b, body in enumerate(regressor.bodies):
        total = pin.Inertia.Zero()
        for link in body.links:
            inertia = _perturbed(link.inertia, rng, tolerances) if link.inertia.mass > 0 else link.inertia
            if link.inertia.mass > 0:
                links[link.name] = inertia
            total += link.placement.act(inertia)
        model.inertias[body_index(robot, body)] = total
        theta[10 * b: 10 * b + 10] = standard_parameters(total)
    efforts = effort_limits(regressor)
    for k, column in enumerate(regressor.columns):
        if column.kind == "inertial":
            continue
        effort = efforts[column.drive]
        if column.kind == "offset":
            theta[k] = drives.offset * effort * rng.uniform(-1.0, 1.0)
        else:
            fraction = {"viscous": drives.viscous, "coulomb": drives.coulomb, "rotor_inertia": drives.rotor_inertia}
            theta[k] = fraction[column.kind] * effort * rng.uniform(0.5, 1.5)
    return DynamicsTruth(robot, regressor, links, theta, model)


def simulate_torques(truth: DynamicsTruth, trajectory, rate: float, noise: float, rng: np.random.Generator,
                     jitter: float = 0.0, quantum: float = 0.0, source: str = "simulated",
                     payload: Payload | None = None) -> TorqueRecording:
    """A recording of ``trajectory`` (anything with ``at(times)`` and ``duration``) on ``truth``.

    Args:
        rate: Nominal sample rate [Hz].
        noise: Torque noise, standard deviation per sample [N m, N].
        jitter: Each clock step is ``(1 + U(-jitter, jitter)) / rate``.
        quantum: Position readings are rounded to multiples of it [rad, m] (0: exact).
        payload: A known payload on the tool frame during the recording (the recording carries it).
    """
    count = int(np.floor(trajectory.duration * rate + 1e-9)) + 1
    steps = np.full(count - 1, 1.0 / rate)
    if jitter:
        steps *= 1.0 + rng.uniform(-jitter, jitter, count - 1)
    times = np.concatenate([[0.0], np.cumsum(steps)])
    times = times[times <= trajectory.duration + 1e-12]
    q, qd, qdd = trajectory.at(times)
    torques = true_torques(truth, q, qd, qdd, payload) + rng.normal(0.0, noise, q.shape)
    readings = np.round(q / quantum) * quantum if quantum else q
    return TorqueRecording(source, truth.robot.joint_names, times, readings, torques, qd.copy(), payload=payload)


def true_torques(truth: DynamicsTruth, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                 payload: Payload | None = None) -> np.ndarray:
    """(N, n) noise-free joint torques: RNEA on the truth's bodies (and a payload on the tool) plus its drive terms."""
    robot, model = truth.robot, truth.model
    if payload is not None:
        model = pin.Model(model)
        last = robot.chain[-1].index
        model.inertias[last] = model.inertias[last] + robot.tool_in_last_joint.act(
            inertia_from_parameters(payload.parameters))
    data = model.createData()
    rigid = np.array([pin.rnea(model, data, c, v, a) for c, v, a in zip(robot.configuration(q), qd, qdd)])
    drive = np.zeros_like(rigid)
    velocity = truth.regressor.drives.coulomb_velocity
    for k, column in enumerate(truth.regressor.columns):
        j, value = column.drive, truth.theta[k]
        if column.kind == "viscous":
            drive[:, j] += value * qd[:, j]
        elif column.kind == "coulomb":
            drive[:, j] += value * np.tanh(qd[:, j] / velocity)
        elif column.kind == "offset":
            drive[:, j] += value
        elif column.kind == "rotor_inertia":
            drive[:, j] += value * qdd[:, j]
    return rigid + drive


def effort_limits(regressor: TorqueRegressor) -> np.ndarray:
    """(n,) each joint's URDF effort limit [N m, N]; twice its RMS gravity torque where the URDF gives none."""
    robot = regressor.robot
    model = robot.chain_model
    limits = np.array([float(model.effortLimit[model.idx_vs[j.index]]) for j in robot.chain])
    fallback = 2.0 * gravity_torque_scale(regressor)
    return np.where((limits > 0) & np.isfinite(limits) & (limits < 1e5), limits, fallback)


def body_index(robot: Robot, body: Body) -> int:
    """The chain model's joint index of ``body``."""
    return next(j.index for j in robot.chain if j.name == body.joint)


def _perturbed(inertia: pin.Inertia, rng: np.random.Generator, tolerances: Tolerances) -> pin.Inertia:
    """A link inertia moved within ``tolerances``, physically consistent by construction."""
    mass = inertia.mass * (1.0 + rng.uniform(-tolerances.mass, tolerances.mass))
    centre = np.asarray(inertia.lever) + rng.uniform(-tolerances.com, tolerances.com, 3)
    about_com = np.asarray(inertia.inertia)
    second = 0.5 * np.trace(about_com) * np.eye(3) - about_com
    values, axes = np.linalg.eigh(second)
    values = np.maximum(values, 0.0) * (1.0 + rng.uniform(-tolerances.moments, tolerances.moments, 3))
    turn = pin.exp3(rng.uniform(-tolerances.axes, tolerances.axes, 3))
    axes = turn @ axes
    second = (mass / inertia.mass) * (axes * values) @ axes.T
    return pin.Inertia(mass, centre, np.trace(second) * np.eye(3) - second)
