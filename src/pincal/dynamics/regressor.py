"""The torque model, linear in its parameters: ``tau = Y(q, qd, qdd) theta``.

Columns of ``Y``, in this order (each named; see :class:`Column`):

1. **Bodies**: 10 standard parameters per chain body (:mod:`pincal.dynamics.bodies`), from
   Pinocchio's ``computeJointTorqueRegressor`` (gravity along -z of the URDF root).
2. **Drives**, per motor ``k`` (the motor of chain joint ``k``), on the motor side when the
   transmission has gears (:mod:`pincal.dynamics.transmission`), with ``v = (G qd)_k`` and
   ``a = (G qdd)_k``; a drive's torque ``tau_k`` reaches joint ``j`` as ``G[k, j] tau_k``:

       viscous        f_v v                       [N m s/rad]
       coulomb        f_c tanh(v / v_c)           [N m]   (a smooth sign; v_c = coulomb_velocity |G_kk|)
       offset         o                           [N m]   (the torque signal's zero)
       rotor_inertia  I_a a                       [kg m^2]

   (prismatic joints: N, N s/m, kg).
3. **Payload** (when identified): 10 standard parameters of a body fixed to the tool frame,
   about the tool frame origin, in the tool frame; nonzero only in recordings that carry it.
4. **Gains** (when identified): ``delta_j``, the correction of joint j's drive gain: the recorded
   torque times ``1 + delta_j`` is the true one. Its column is ``-tau_recorded`` on joint j's row.

A known payload's torque is not a column: :meth:`TorqueRegressor.known_torques` gives it, and the
fit's target is the recorded torque minus it.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.dynamics.bodies import STANDARD_SUFFIXES, STANDARD_UNITS, Body, chain_bodies, standard_parameters
from pincal.dynamics.recording import Payload
from pincal.dynamics.signals import Motion
from pincal.dynamics.transmission import Transmission
from pincal.model.robot import Robot

#: The torque formula, for the report and the parameter file.
FORMULA = ("tau = Y(q, qd, qdd) theta_bodies + G^T [f_v (G qd) + f_c tanh((G qd) / (v_c |diag G|)) + o + I_a (G qdd)]"
           " (per motor, elementwise); Y is Pinocchio's computeJointTorqueRegressor, theta_bodies the 10 standard "
           "parameters per body [m, m c, I about the joint origin] in the joint frame, gravity -z of the URDF root")

#: Samples per block when the regressor is built (bounded memory for long recordings).
BLOCK = 4096
DRIVE_TERMS = ("viscous", "coulomb", "offset", "rotor_inertia")


@dataclass(frozen=True)
class DriveModel:
    """Which drive terms the model holds, and the smooth Coulomb law's velocity.

    Attributes:
        terms: Subset of ``viscous, coulomb, offset, rotor_inertia``.
        coulomb_velocity: ``v_c`` [rad/s, m/s], joint side: ``f_c tanh(v / v_c)`` is 76% of ``f_c`` at ``v_c``.
    """

    terms: tuple[str, ...] = DRIVE_TERMS
    coulomb_velocity: float = 0.01

    def __post_init__(self) -> None:
        unknown = [t for t in self.terms if t not in DRIVE_TERMS]
        if unknown:
            raise ValueError(f"unknown drive terms {unknown}: use {DRIVE_TERMS}")


@dataclass(frozen=True)
class Column:
    """One parameter: its name, unit and kind, and the body or drive it belongs to (else None)."""

    name: str
    unit: str
    kind: str
    body: int | None = None
    drive: int | None = None


class TorqueRegressor:
    """``tau = Y theta`` for a chain, its transmission and drive terms (see the module's docstring).

    Args:
        robot: The chain (``robot.chain_model``).
        transmission: Gears and coupling; default none.
        drives: The drive terms.
        payload_identified: Add the 10 columns of an unknown payload.
        gains_identified: Add a drive-gain correction per joint.
    """

    def __init__(self, robot: Robot, transmission: Transmission | None = None, drives: DriveModel = DriveModel(),
                 payload_identified: bool = False, gains_identified: bool = False) -> None:
        self.robot = robot
        self.transmission = transmission or Transmission.direct(robot.joint_names)
        if self.transmission.joint_names != robot.joint_names:
            raise ValueError("the transmission's joints are not the chain's")
        self.drives = drives
        self.payload_identified = payload_identified
        self.gains_identified = gains_identified
        self.bodies: tuple[Body, ...] = chain_bodies(robot)
        self.columns: tuple[Column, ...] = self._columns()
        self._data = robot.chain_model.createData()
        tool = robot.tool_in_last_joint
        self._payload_map = parameters_map(tool)

    # ------------------------------------------------------------------ the parameters

    @property
    def n_joints(self) -> int:
        return self.robot.n_joints

    @property
    def n_parameters(self) -> int:
        return len(self.columns)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.columns)

    def indices(self, kind: str) -> np.ndarray:
        """Indices of the columns of one kind (``inertial``, ``viscous``, ..., ``payload``, ``gain``)."""
        return np.array([k for k, c in enumerate(self.columns) if c.kind == kind], dtype=int)

    def nominal(self) -> np.ndarray:
        """The URDF's parameters: its inertials; zero for every drive term, payload and gain correction.

        A URDF's ``<dynamics damping friction>`` are not taken: they are mostly a simulator's tuning
        (TIAGo's torso has ``damping="1000"``), not measured friction.
        """
        theta = np.zeros(self.n_parameters)
        for b, body in enumerate(self.bodies):
            theta[10 * b: 10 * b + 10] = standard_parameters(body.nominal)
        return theta

    def _columns(self) -> tuple[Column, ...]:
        columns = []
        for b, body in enumerate(self.bodies):
            for suffix, unit in zip(STANDARD_SUFFIXES, STANDARD_UNITS):
                columns.append(Column(f"{body.name}.{suffix}", unit, "inertial", body=b))
        for k, joint in enumerate(self.robot.chain):
            units = _drive_units(joint.prismatic and self.transmission.is_direct)
            for term in self.drives.terms:
                columns.append(Column(f"{joint.name}.{term}", units[term], term, drive=k))
        if self.payload_identified:
            columns += [Column(f"payload.{s}", u, "payload") for s, u in zip(STANDARD_SUFFIXES, STANDARD_UNITS)]
        if self.gains_identified:
            columns += [Column(f"{j.name}.gain", "1", "gain", drive=k) for k, j in enumerate(self.robot.chain)]
        return tuple(columns)

    # ------------------------------------------------------------------ the model

    def matrix(self, motion: Motion, payload: Payload | None = None) -> np.ndarray:
        """(M, n, p) regressor at every sample of ``motion`` (``payload``: the one these samples carry)."""
        return np.concatenate(list(self.blocks(motion, payload)), axis=0)

    def blocks(self, motion: Motion, payload: Payload | None = None, size: int = BLOCK):
        """The regressor in blocks of ``size`` samples: (m, n, p) arrays."""
        for start in range(0, motion.n_samples, size):
            yield self._block(motion, slice(start, min(start + size, motion.n_samples)), payload)

    def matrix_and_known(self, motion: Motion, payload: Payload | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(M, n, p) the regressor and (M, n) the known payload's torques, from one pass of Pinocchio."""
        rigid = self._rigid(motion, slice(0, motion.n_samples))
        known = np.zeros((motion.n_samples, self.n_joints))
        if payload is not None and payload.known:
            known = rigid[:, :, -10:] @ (self._payload_map @ payload.parameters)
        return self._block(motion, slice(0, motion.n_samples), payload, rigid), known

    def known_torques(self, motion: Motion, payload: Payload | None) -> np.ndarray:
        """(M, n) the torques of a known payload [N m] (zero without one)."""
        known = np.zeros((motion.n_samples, self.n_joints))
        if payload is None or not payload.known:
            return known
        in_joint = self._payload_map @ payload.parameters
        for start in range(0, motion.n_samples, BLOCK):
            pick = slice(start, min(start + BLOCK, motion.n_samples))
            known[pick] = self._rigid(motion, pick)[:, :, -10:] @ in_joint
        return known

    def predict(self, theta: np.ndarray, motion: Motion, payload: Payload | None = None) -> np.ndarray:
        """(M, n) joint torques [N m, N] of parameters ``theta`` (gain corrections left out: physical torques)."""
        theta = np.where([c.kind == "gain" for c in self.columns], 0.0, theta)
        out = np.empty((motion.n_samples, self.n_joints))
        start = 0
        for block in self.blocks(motion, payload):
            out[start:start + len(block)] = block @ theta
            start += len(block)
        return out + self.known_torques(motion, payload)

    def predict_many(self, thetas: list[np.ndarray], motion: Motion, payload: Payload | None = None) -> list[np.ndarray]:
        """:meth:`predict` for several parameter vectors, the regressor built once."""
        gains = np.array([c.kind == "gain" for c in self.columns])
        stacked = np.stack([np.where(gains, 0.0, theta) for theta in thetas], axis=1)  # (p, k)
        out = np.empty((len(thetas), motion.n_samples, self.n_joints))
        start = 0
        for block in self.blocks(motion, payload):
            out[:, start:start + len(block)] = np.moveaxis(block @ stacked, 2, 0)
            start += len(block)
        known = self.known_torques(motion, payload)
        return [out[k] + known for k in range(len(thetas))]

    def corrected(self, theta: np.ndarray, torques: np.ndarray) -> np.ndarray:
        """Recorded torques with the identified gain corrections applied: ``tau (1 + delta)``."""
        if not self.gains_identified:
            return torques
        return torques * (1.0 + theta[self.indices("gain")])

    def compute_error(self, theta: np.ndarray, motion: Motion, payload: Payload | None = None) -> np.ndarray:
        """(M, n) predicted minus recorded torque [N m] (gain-corrected), as the kinematic models state theirs."""
        return self.predict(theta, motion, payload) - self.corrected(theta, motion.torques)

    def linearize(self, motion: Motion, payload: Payload | None = None) -> np.ndarray:
        """(M, n, p) d(error)/d(theta): the regressor, constant (the model is linear)."""
        return self.matrix(motion, payload)

    def coulomb_features(self, qd: np.ndarray) -> np.ndarray:
        """(N, n) ``tanh(v_k / (v_c |G_kk|))`` per motor ``k``, from joint velocities (N, n)."""
        gear = self.transmission.gear
        return np.tanh(self.transmission.motor_rates(qd) / (self.drives.coulomb_velocity * np.abs(np.diag(gear))))

    def support(self, joint: int) -> np.ndarray:
        """Indices of the columns that can be nonzero in joint ``joint``'s rows: the bodies it carries (itself
        and those after it in the chain), the drives that act on it, the payload and its own gain."""
        keep = []
        for k, c in enumerate(self.columns):
            if c.kind == "inertial":
                keep.append(c.body >= joint)
            elif c.kind == "gain":
                keep.append(c.drive == joint)
            elif c.kind == "payload":
                keep.append(True)
            else:
                keep.append(self.transmission.gear[c.drive, joint] != 0.0)
        return np.nonzero(keep)[0]

    def _rigid(self, motion: Motion, pick: slice) -> np.ndarray:
        """(m, n, 10 n) Pinocchio's joint torque regressor of the chain's bodies."""
        model, data = self.robot.chain_model, self._data
        configurations = self.robot.configuration(motion.q[pick])
        qd, qdd = motion.qd[pick], motion.qdd[pick]
        out = np.empty((len(configurations), self.n_joints, 10 * self.n_joints))
        for i, q in enumerate(configurations):
            out[i] = pin.computeJointTorqueRegressor(model, data, q, qd[i], qdd[i])
        return out

    def _block(self, motion: Motion, pick: slice, payload: Payload | None, rigid: np.ndarray | None = None) -> np.ndarray:
        rigid = self._rigid(motion, pick) if rigid is None else rigid
        m, n = rigid.shape[0], self.n_joints
        parts = [rigid]
        gear = self.transmission.gear
        if self.drives.terms:
            velocity = self.transmission.motor_rates(motion.qd[pick])
            features = {
                "viscous": velocity,
                "coulomb": self.coulomb_features(motion.qd[pick]),
                "offset": np.ones_like(velocity),
                "rotor_inertia": self.transmission.motor_rates(motion.qdd[pick]),
            }
            drives = np.stack([features[t] for t in self.drives.terms], axis=2)  # (m, motor, term)
            # joint j's row: G[k, j] times motor k's features
            parts.append(np.einsum("kj,mkt->mjkt", gear, drives).reshape(m, n, -1))
        if self.payload_identified:
            carried = payload is not None and not payload.known
            parts.append(rigid[:, :, -10:] @ self._payload_map if carried else np.zeros((m, n, 10)))
        if self.gains_identified:
            torques = np.nan_to_num(motion.torques[pick])
            parts.append(-torques[:, :, None] * np.eye(n)[None])
        return np.concatenate(parts, axis=2) if len(parts) > 1 else rigid


def parameters_map(placement: pin.SE3) -> np.ndarray:
    """(10, 10) matrix taking a body's standard parameters in frame B to those in frame A, ``placement`` = A <- B.

    With ``R, p`` the placement, ``h = m c`` and ``I`` about the frame origin:
    ``h_A = R h + m p`` and ``I_A = R I R^T + 2 (p . R h) 1 - p (R h)^T - (R h) p^T + m (|p|^2 1 - p p^T)``.
    """
    rotation, p = placement.rotation, placement.translation
    out = np.zeros((10, 10))
    for i, e in enumerate(np.eye(10)):
        m, h = e[0], e[1:4]
        ixx, ixy, iyy, ixz, iyz, izz = e[4:]
        inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        rh = rotation @ h
        moved = (rotation @ inertia @ rotation.T + 2 * (p @ rh) * np.eye(3) - np.outer(p, rh) - np.outer(rh, p)
                 + m * ((p @ p) * np.eye(3) - np.outer(p, p)))
        out[:, i] = [m, *(rotation @ h + m * p), moved[0, 0], moved[0, 1], moved[1, 1], moved[0, 2], moved[1, 2],
                     moved[2, 2]]
    return out


def _drive_units(prismatic: bool) -> dict[str, str]:
    if prismatic:
        return {"viscous": "N s/m", "coulomb": "N", "offset": "N", "rotor_inertia": "kg"}
    return {"viscous": "N m s/rad", "coulomb": "N m", "offset": "N m", "rotor_inertia": "kg m^2"}
