"""A plausible size for every parameter: what "well identified" and the URDF prior are measured in.

A parameter's scale is the size it could plausibly have on this robot:

- body ``b`` (nominal mass ``m``, at least 0.1 kg; length ``L``, see
  :func:`pincal.dynamics.bodies.characteristic_length`): ``m`` for the mass,
  ``m L`` for the first moments, ``m L^2`` for the inertias;
- drive ``k`` (gear ratio ``g = |G_kk|``; ``tau_k`` the RMS gravity torque on
  its joint over the joint ranges, at least 1 N m or 1% of the largest
  joint's): Coulomb friction and offset ``0.1 tau_k / g``, viscous friction
  ``0.1 tau_k / g^2`` per rad/s, rotor inertia ``I_k / g^2`` with ``I_k`` the
  inertia scales of the bodies the joint carries;
- payload: 1 kg at 0.1 m; gain correction: 0.1.

Columns are scaled by them before a rank decision (metres against
kilograms against N m s/rad), and a parameter whose standard deviation from
the data would exceed its scale is not identified (see
:mod:`pincal.dynamics.base_parameters`).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from pincal.dynamics.bodies import characteristic_length
from pincal.dynamics.regressor import TorqueRegressor

_MIN_MASS = 0.1
_PAYLOAD = np.array([1.0, 0.1, 0.1, 0.1, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01])


def parameter_scales(regressor: TorqueRegressor, samples: int = 200, seed: int = 0) -> np.ndarray:
    """(p,) the scale of every column of ``regressor`` (see the module's docstring)."""
    lengths = body_lengths(regressor)
    masses = np.array([max(body.nominal.mass, _MIN_MASS) for body in regressor.bodies])
    inertia_scales = masses * lengths**2
    carried = np.cumsum(inertia_scales[::-1])[::-1]  # the bodies each joint carries
    torque = gravity_torque_scale(regressor, samples, seed)
    gear = np.abs(np.diag(regressor.transmission.gear))
    scales = np.empty(regressor.n_parameters)
    for k, column in enumerate(regressor.columns):
        if column.kind == "inertial":
            b, i = column.body, k - 10 * column.body
            scales[k] = masses[b] * (1.0 if i == 0 else lengths[b] if i < 4 else lengths[b] ** 2)
        elif column.kind in ("coulomb", "offset"):
            scales[k] = 0.1 * torque[column.drive] / gear[column.drive]
        elif column.kind == "viscous":
            scales[k] = 0.1 * torque[column.drive] / gear[column.drive] ** 2
        elif column.kind == "rotor_inertia":
            scales[k] = carried[column.drive] / gear[column.drive] ** 2
        elif column.kind == "payload":
            scales[k] = _PAYLOAD[len([c for c in regressor.columns[:k] if c.kind == "payload"])]
        else:
            scales[k] = 0.1
    return scales


def body_lengths(regressor: TorqueRegressor) -> np.ndarray:
    """(bodies,) each body's characteristic length [m] (:func:`pincal.dynamics.bodies.characteristic_length`)."""
    robot = regressor.robot
    placements = robot.nominal_placements()
    lengths = []
    for b, body in enumerate(regressor.bodies):
        following = placements[b + 1] if b + 1 < len(placements) else robot.tool_in_last_joint
        lengths.append(characteristic_length(body, following))
    return np.array(lengths)


def gravity_torque_scale(regressor: TorqueRegressor, samples: int = 200, seed: int = 0) -> np.ndarray:
    """(n,) RMS gravity torque of the nominal model per joint over random configurations [N m, N],
    at least 1 N m and 1% of the largest joint's."""
    robot = regressor.robot
    rng = np.random.default_rng(seed)
    model = robot.chain_model
    data = model.createData()
    torques = np.array([pin.computeGeneralizedGravity(model, data, q)
                        for q in robot.configuration(robot.random_joint_positions(samples, rng))])
    rms = np.sqrt(np.mean(torques**2, axis=0))
    return np.maximum(rms, max(1.0, 0.01 * float(rms.max())))
