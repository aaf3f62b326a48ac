"""The result of a dynamic identification, and what it gives back: torques, tables, a URDF, a parameter file.

    result = pincal.identify_dynamics(robot, recording)
    tau = result.predict(q, qd, qdd)          # (N, n) joint torques [N m, N]
    for row in result.parameter_table(): ...  # name, unit, value, nominal, std
    result.write_urdf("identified.urdf")      # only the chain links' <inertial> (and <dynamics>) changed
"""

from __future__ import annotations

import os

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.dynamics.bodies import check_consistent, inertia_from_parameters, standard_parameters
from pincal.dynamics.consistent import ConsistentFit, WeightChoice, is_consistent
from pincal.dynamics.least_squares import LeastSquaresFit
from pincal.dynamics.recording import Payload
from pincal.dynamics.regressor import TorqueRegressor, parameters_map
from pincal.dynamics.signal_checks import SignalChecks
from pincal.dynamics.signals import Motion, Processed
from pincal.dynamics.validation import Validation
from pincal.errors import RobotError
from pincal.model.robot import Robot

@dataclass(frozen=True, eq=False)
class RecordingSummary:
    """One recording (or block of one) as the identification used it.

    Attributes:
        source: The recording and its rows.
        role: ``training`` or ``held-out``.
        processed: Its signal stage (rate, cut-off, decimation, pieces, the filtered grid).
        checks: What is wrong with its signals (None for a held-out block of a training recording:
            that recording's checks apply).
        usable: (n,) the joints whose torque is fitted or scored in it.
    """

    source: str
    role: str
    processed: Processed
    checks: SignalChecks | None
    usable: np.ndarray


@dataclass(frozen=True, eq=False)
class DynamicsResult:
    """Everything a dynamic identification found (see :func:`pincal.identify_dynamics`).

    Attributes:
        robot: The chain.
        regressor: The torque model (its ``columns`` name every parameter).
        settings: How it was identified.
        theta: (p,) the identified parameters (physically consistent fit, unless least squares was asked for).
        nominal: (p,) the URDF's parameters.
        nominal_with_offsets: (p,) the URDF's with each drive's torque offset fitted (the reference).
        least_squares: The weighted least-squares fit of the base parameters.
        consistent: The physically consistent fit (None with ``method="least-squares"``).
        weight_choice: How the prior's weight was chosen (None when stated).
        validation: Held-out figures.
        recordings: Each training and held-out recording's signal stage and checks.
        cutoff: The low-pass cut-off [Hz].
        bandwidth: The motion's bandwidth it was chosen from [Hz] (None: the cut-off was stated).
        scales: (p,) the parameters' scales.
        train_rows: Torque rows fitted.
    """

    robot: Robot
    regressor: TorqueRegressor
    settings: object
    theta: np.ndarray
    nominal: np.ndarray
    nominal_with_offsets: np.ndarray
    least_squares: LeastSquaresFit
    consistent: ConsistentFit | None
    weight_choice: WeightChoice | None
    validation: Validation
    recordings: tuple[RecordingSummary, ...]
    cutoff: float
    bandwidth: float | None
    scales: np.ndarray
    train_rows: int

    # ------------------------------------------------------------------ using it

    def cutoff_text(self) -> str:
        """How the low-pass cut-off was chosen, in a sentence."""
        if self.bandwidth is None:
            return f"{self.cutoff:.4g} Hz (stated)"
        factor = self.settings.filter.bandwidth_factor
        capped = "" if abs(self.cutoff - factor * self.bandwidth) < 1e-9 * self.cutoff else ", capped below Nyquist"
        return (f"{self.cutoff:.4g} Hz ({factor:g} x the motion's {self.bandwidth:.3g} Hz bandwidth: "
                f"{100 * self.settings.filter.power_fraction:g}% of the position power lies below it{capped})")

    def predict(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, payload: Payload | None = None) -> np.ndarray:
        """(N, n) joint torques [N m, N] at positions ``q`` [rad, m], velocities and accelerations (N, n)."""
        q, qd, qdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, qd, qdd))
        motion = Motion(np.zeros(len(q)), q, qd, qdd, np.zeros_like(q))
        return self.regressor.predict(self.theta, motion, payload)

    @property
    def consistent_bodies(self) -> np.ndarray:
        """(bodies,) whether each identified body is physically consistent."""
        return is_consistent(self.regressor, self.theta, 1e-9)

    @property
    def worse_than_nominal(self) -> bool:
        """The identified model predicts the held-out torques worse than the URDF (with offsets) does."""
        return self.validation.normalised("identified") > self.validation.normalised("nominal")

    # ------------------------------------------------------------------ tables

    def parameter_table(self) -> list[dict]:
        """One row per parameter: name, unit, kind, value, nominal, least_squares and std.

        ``std`` is the standard deviation where the parameter is a base parameter on its own (nothing
        folded into it) and identified; None where the data determines it only in a combination, or not
        at all (see :meth:`base_parameter_table`).
        """
        base = self.least_squares.base
        alone = {}
        for i, column in enumerate(base.base):
            if np.count_nonzero(base.combination[i]) == 1:
                alone[int(column)] = float(self.least_squares.std[i])
        rows = []
        for k, column in enumerate(self.regressor.columns):
            rows.append({"name": column.name, "unit": column.unit, "kind": column.kind, "value": float(self.theta[k]),
                         "nominal": float(self.nominal[k]), "least_squares": float(self.least_squares.theta[k]),
                         "std": alone.get(k)})
        return rows

    def base_parameter_table(self) -> list[dict]:
        """One row per base parameter: what it combines, its value (identified fit and least squares), std."""
        ls = self.least_squares
        base = ls.base
        values = base.values(self.theta)
        rows = []
        for i, column in enumerate(base.base):
            rows.append({"name": self.regressor.names[column], "combination": base.text(i),
                         "unit": self.regressor.columns[column].unit, "value": float(values[i]),
                         "least_squares": float(ls.values[i]),
                         "std": float(ls.std[i]),
                         "identified": bool(base.identified[i])})
        return rows

    def not_identifiable(self) -> list[dict]:
        """The parameters the data cannot determine: folded into base parameters, or too weakly seen."""
        base = self.least_squares.base
        rows = []
        for column in base.dependent:
            into = [self.regressor.names[base.base[i]] for i in base.merged_into(int(column))]
            rows.append({"name": self.regressor.names[column], "reason": "combination" if into else "no effect",
                         "merged_into": into})
        for i, column in enumerate(base.base):
            if not base.identified[i]:
                std = self.scales[column] / base.new_part[i]
                rows.append({"name": self.regressor.names[column], "reason": "weak",
                             "text": f"the data would determine it to {std:.3g} {self.regressor.columns[column].unit} "
                                     f"(std), more than its scale {self.scales[column]:.3g}: left to the prior"})
        return rows

    # ------------------------------------------------------------------ files

    def link_inertials(self) -> dict[str, pin.Inertia]:
        """Carrier link -> its new inertia (about the link frame origin, in the link frame): the identified
        body minus the links that keep their URDF inertials.

        Raises:
            RobotError: A link would not be physically consistent (least squares' parameters, say).
        """
        out = {}
        for b, body in enumerate(self.regressor.bodies):
            parameters = self.theta[10 * b: 10 * b + 10] - standard_parameters(body.kept_inertia())
            link = body.carrier_link()
            in_link = parameters_map(link.placement.inverse()) @ parameters
            if not in_link[0] > 0:
                raise RobotError(f"the identified body of {body.joint} leaves link {link.name!r} a mass of "
                                 f"{in_link[0]:.3g} kg: not physically consistent, no URDF can hold it")
            inertia = inertia_from_parameters(in_link)
            check_consistent(inertia, f"link {link.name!r} (body of {body.joint})", 1e-9)
            out[link.name] = inertia
        return out

    def joint_dynamics(self) -> dict[str, tuple[float, float]]:
        """Joint -> URDF ``<dynamics damping friction>`` (joint side) where one motor drives it alone."""
        gear = self.regressor.transmission.gear
        out = {}
        for k, joint in enumerate(self.robot.chain):
            if np.count_nonzero(gear[:, k]) != 1 or np.count_nonzero(gear[k]) != 1:
                continue  # coupled: no URDF field holds it
            values = {}
            for term in ("viscous", "coulomb"):
                index = self._drive_index(k, term)
                values[term] = 0.0 if index is None else float(self.theta[index])
            ratio = abs(gear[k, k])
            out[joint.name] = (values["viscous"] * ratio**2, values["coulomb"] * ratio)
        return out

    def _drive_index(self, drive: int, term: str) -> int | None:
        for k, column in enumerate(self.regressor.columns):
            if column.drive == drive and column.kind == term:
                return k
        return None

    def urdf_bytes(self) -> bytes:
        """The input URDF with the chain links' ``<inertial>`` and the joints' ``<dynamics>`` changed."""
        from pincal.dynamics.urdf_inertials import patch_inertials

        note = ("pincal dynamic identification: the chain links' inertials are identified; offsets and rotor "
                "inertia are in the parameter file")
        return patch_inertials(self.robot.urdf, self.link_inertials(), self.joint_dynamics(), note)

    def write_urdf(self, path: str | os.PathLike) -> None:
        """Write :meth:`urdf_bytes` to ``path`` atomically (never over the input URDF)."""
        from pincal.errors import OutputError
        from pincal.io.files import same_file, write_atomically

        if same_file(self.robot.urdf_path, path):
            raise OutputError(f"{path}: refusing to overwrite the source URDF {self.robot.urdf_path}")
        write_atomically(path, self.urdf_bytes())

    def parameters_document(self) -> dict:
        """Every parameter with formula and units (the parameter YAML; see :mod:`pincal.dynamics.parameter_file`)."""
        from pincal.dynamics.parameter_file import parameters_document

        return parameters_document(self.regressor, self.theta, self.least_squares.noise)

    def write_parameters(self, path: str | os.PathLike) -> None:
        from pincal.io.files import write_atomically
        from pincal.io.documents import document_bytes

        write_atomically(path, document_bytes(self.parameters_document(), path))
