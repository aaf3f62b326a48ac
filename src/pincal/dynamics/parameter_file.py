"""The parameter file (YAML or JSON): every identified (or simulated) parameter, with formula and units.

Layout::

    kind: pincal-dynamics-parameters
    formula: tau = ...                      (see pincal.dynamics.regressor.FORMULA)
    coulomb_velocity: 0.01                  (v_c [rad/s, m/s], joint side)
    transmission: {formula, gear, drive_gains, position_offsets, motor_positions, joints}
    bodies:                                 (one per chain joint, its joint frame, about the joint origin)
      - {joint, link, m [kg], mx, my, mz [kg m], Ixx, Ixy, Iyy, Ixz, Iyz, Izz [kg m^2],
         com [m], inertia_about_com [kg m^2, 3x3]}
    drives:                                 (one per motor; motor side when the transmission has gears)
      - {joint, viscous [N m s/rad], coulomb [N m], offset [N m], rotor_inertia [kg m^2]}
    payload: {...} or null
    gains: {joint: delta} or null           (true torque = recorded x (1 + delta))
    noise: {joint: sigma [N m]}             (held-out noise of the fit; absent for a simulated truth)
    units: {...}
"""

from __future__ import annotations

import numpy as np

from pincal.dynamics.bodies import STANDARD_SUFFIXES, inertia_from_parameters
from pincal.dynamics.regressor import DRIVE_TERMS, TorqueRegressor
from pincal.errors import DataError

KIND = "pincal-dynamics-parameters"
UNITS = {
    "m": "kg", "mx, my, mz": "kg m (mass times the centre of mass)",
    "Ixx ... Izz": "kg m^2 (about the joint origin, joint frame)", "com": "m", "inertia_about_com": "kg m^2",
    "viscous": "N m s/rad (N s/m)", "coulomb": "N m (N)", "offset": "N m (N)", "rotor_inertia": "kg m^2 (kg)",
    "coulomb_velocity": "rad/s (m/s)", "noise": "N m (N)",
}


def parameters_document(regressor: TorqueRegressor, theta: np.ndarray, noise: np.ndarray | None = None) -> dict:
    """The parameter file's content for parameters ``theta`` of ``regressor``."""
    from pincal.dynamics.regressor import FORMULA

    bodies = []
    for b, body in enumerate(regressor.bodies):
        values = theta[10 * b: 10 * b + 10]
        entry = {"joint": body.joint, "link": body.name}
        entry.update({suffix: float(v) for suffix, v in zip(STANDARD_SUFFIXES, values)})
        if values[0] > 0:
            inertia = inertia_from_parameters(values)
            entry["com"] = [float(v) for v in inertia.lever]
            entry["inertia_about_com"] = np.asarray(inertia.inertia).tolist()
        bodies.append(entry)
    drives = []
    for k, joint in enumerate(regressor.robot.chain):
        entry = {"joint": joint.name}
        for index, column in enumerate(regressor.columns):
            if column.drive == k and column.kind in DRIVE_TERMS:
                entry[column.kind] = float(theta[index])
        drives.append(entry)
    payload = regressor.indices("payload")
    gains = regressor.indices("gain")
    document = {
        "kind": KIND,
        "formula": FORMULA,
        "coulomb_velocity": regressor.drives.coulomb_velocity,
        "transmission": regressor.transmission.as_document(),
        "bodies": bodies,
        "drives": drives,
        "payload": {s: float(theta[i]) for s, i in zip(STANDARD_SUFFIXES, payload)} if len(payload) else None,
        "gains": {j.name: float(theta[i]) for j, i in zip(regressor.robot.chain, gains)} if len(gains) else None,
        "units": UNITS,
    }
    if noise is not None:
        document["noise"] = {j.name: (None if np.isnan(s) else float(s)) for j, s in zip(regressor.robot.chain, noise)}
    return document


def theta_from_document(regressor: TorqueRegressor, document: dict, where: str) -> np.ndarray:
    """The parameter vector of ``regressor`` from a parameter file's content (terms it lacks: zero)."""
    if not isinstance(document, dict) or document.get("kind") != KIND:
        raise DataError(f"{where}: not a pincal dynamics parameter file (kind {KIND!r})")
    theta = np.zeros(regressor.n_parameters)
    try:
        bodies = {entry["joint"]: entry for entry in document["bodies"]}
        drives = {entry["joint"]: entry for entry in document["drives"]}
        for k, column in enumerate(regressor.columns):
            if column.kind == "inertial":
                body = regressor.bodies[column.body]
                theta[k] = float(bodies[body.joint][column.name.rsplit(".", 1)[1]])
            elif column.kind in DRIVE_TERMS:
                theta[k] = float(drives[regressor.robot.joint_names[column.drive]].get(column.kind, 0.0))
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{where}: malformed parameter file ({exc!r} missing or not a number)") from None
    return theta
