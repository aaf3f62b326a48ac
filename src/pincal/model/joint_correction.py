r"""Configuration-dependent joint corrections: the hook between joint readings and model angles.

A calibrated model is driven by *model angles*

.. math::

    \theta = c + e(c)

where ``c`` are the joint readings (or commands) in the calibrated URDF's
convention, encoder offsets already folded into the joint origins, and
``e`` a small, smooth correction that depends on the configuration
(harmonics of a joint's own reading, gravity compliance, ...). A purely
geometric calibration has ``e = 0``.

Compensation needs the inverse: the command ``c`` that gives a wanted model
angle ``theta*``. :func:`commands_for` solves ``c + e(c) = theta*`` by
fixed-point iteration, ``c <- theta* - e(c)``, which contracts as long as
``e`` changes by less than its argument does (``|de/dc| < 1``; joint errors
are milliradians per radian).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from pincal.records import dataclass
from pincal.errors import DataError
from pincal.model.joint_errors import Compliance, ErrorTerm, Harmonic, Payload, model_features

#: |c + e(c) - theta*| below this [rad] / [m] ends the fixed-point iteration.
COMMAND_TOLERANCE = 1e-13
#: Fixed-point iterations before a row is declared not to converge.
MAX_COMMAND_ITERATIONS = 100


@runtime_checkable
class JointCorrection(Protocol):
    """A configuration-dependent correction of the joint readings.

    ``__call__(readings)`` takes (N, n) readings [rad] / [m] in chain order
    (calibrated URDF's convention, offsets folded) and returns the (N, n)
    correction ``e`` such that the model angles are ``readings + e``.
    ``as_document()`` gives what :func:`correction_from_document` reads back.
    """

    def __call__(self, readings: np.ndarray) -> np.ndarray: ...

    def as_document(self) -> dict: ...


@dataclass(frozen=True)
class NoCorrection:
    """The correction of a geometric calibration: none (model angle = reading)."""

    def __call__(self, readings: np.ndarray) -> np.ndarray:
        return np.zeros_like(np.asarray(readings, dtype=float))

    def as_document(self) -> dict:
        return {"kind": "none"}


@dataclass(frozen=True, eq=False, repr=False)  # arrays: neither compared nor printed
class CommandSolution:
    """Commands for wanted model angles.

    Attributes:
        commands: (N, n) joint commands [rad] / [m].
        residual: (N,) max |c + e(c) - theta*| per row [rad] / [m].
        converged: (N,) True where the residual is below :data:`COMMAND_TOLERANCE`.
    """

    commands: np.ndarray
    residual: np.ndarray
    converged: np.ndarray


def commands_for(correction: JointCorrection, model_angles: np.ndarray) -> CommandSolution:
    """The commands ``c`` with ``c + e(c) = model_angles``, all rows at once (fixed-point iteration).

    Args:
        correction: The joint correction ``e``.
        model_angles: (N, n) wanted model angles [rad] / [m].
    """
    target = np.atleast_2d(np.asarray(model_angles, dtype=float))
    commands = target - correction(target)
    residual = _residual(correction, commands, target)
    for _ in range(MAX_COMMAND_ITERATIONS):
        if np.all(residual <= COMMAND_TOLERANCE):
            break
        commands = target - correction(commands)
        residual = _residual(correction, commands, target)
    return CommandSolution(commands, residual, residual <= COMMAND_TOLERANCE)


def _residual(correction: JointCorrection, commands: np.ndarray, target: np.ndarray) -> np.ndarray:
    return np.max(np.abs(commands + correction(commands) - target), axis=1, initial=0.0)


#: What the joint-error document says of itself.
JOINT_ERRORS_FORMULA = (
    "model angle = reading + correction(reading) with the encoder offsets folded into the URDF's joint origins "
    "(reading + encoder offset + correction(reading) where they are kept apart); correction of a joint = the sum "
    "of its terms: harmonic.sinH * sin(H q) + harmonic.cosH * cos(H q), q the joint's own reading [rad], "
    "coefficients [rad]; compliance * tau(q), tau the torque gravity exerts on the joint [N m] at the readings "
    "(minus Pinocchio's computeGeneralizedGravity on the nominal URDF with the payload), compliance [rad/(N m)]"
)
#: The models a joint-error document can name, by name.
_MODELS = {"harmonic", "compliance"}


@dataclass(frozen=True, eq=False, repr=False)  # arrays: neither compared nor printed
class JointErrorCorrection:
    """Calibrated joint errors as a correction of the readings: ``e(q) = features(q) @ weights``.

    Attributes:
        robot: The nominal robot (chain, and inertias for the gravity torques).
        models: The joint error models (:mod:`pincal.model.joint_errors`).
        terms: Their terms, in weight order.
        weights: (T,) the calibrated weights ([rad], [rad/(N m)]).
    """

    robot: object
    models: tuple
    terms: tuple[ErrorTerm, ...]
    weights: np.ndarray

    def __call__(self, readings: np.ndarray, payload: np.ndarray | None = None) -> np.ndarray:
        """(N, n) the correction of (N, n) readings [rad]; ``payload``: (N,) masses [kg] (default: the model's)."""
        readings = np.atleast_2d(np.asarray(readings, dtype=float))
        features = model_features(self.robot, self.models, self.terms, readings, payload)
        out = np.zeros((readings.shape[1], readings.shape[0]))
        np.add.at(out, [t.joint for t in self.terms], self.weights[:, None] * features)
        return out.T

    def as_document(self) -> dict:
        joints = {j.name: {} for j in self.robot.chain}
        for term, weight in zip(self.terms, self.weights):
            joints[self.robot.chain[term.joint].name][term.kind] = float(weight)
        return {
            "kind": "joint-errors",
            "formula": JOINT_ERRORS_FORMULA,
            "units": {"reading": "rad", "harmonic": "rad", "compliance": "rad/(N m)", "torque": "N m"},
            "models": {m.name: m.as_document() for m in self.models},
            "joints": joints,
        }

    @classmethod
    def from_document(cls, document: dict, robot, source: str) -> "JointErrorCorrection":
        """The correction :meth:`as_document` wrote, for ``robot`` (its chain must be the document's)."""
        models_section, joints = document.get("models"), document.get("joints")
        if not isinstance(models_section, dict) or not isinstance(joints, dict) or set(models_section) - _MODELS:
            raise DataError(f"{source}: joint errors need 'models' ({', '.join(sorted(_MODELS))}) and 'joints'")
        models = tuple(_model(name, models_section[name], source) for name in ("harmonic", "compliance")
                       if name in models_section)
        if set(joints) != set(robot.joint_names):
            raise DataError(f"{source}: joint errors name the joints {sorted(joints)}, not the chain's "
                            f"{list(robot.joint_names)}")
        terms, weights = [], []
        for model in models:
            for k, name in enumerate(robot.joint_names):
                entry = joints[name]
                for kind, value in (entry.items() if isinstance(entry, dict) else ()):
                    if kind.split(".")[0] != model.name:
                        continue
                    if not isinstance(value, (int, float)) or not np.isfinite(value):
                        raise DataError(f"{source}: joint errors of {name}: {kind} is not a finite number")
                    unit = "rad/(N m)" if model.name == "compliance" else "rad"
                    terms.append(ErrorTerm(k, model.name, kind, unit, float("nan")))
                    weights.append(float(value))
        known = {f"harmonic.{f}{h}" for f in ("sin", "cos") for h in (1, 2)} | {"compliance"}
        unknown = sorted({kind for entry in joints.values() if isinstance(entry, dict) for kind in entry} - known)
        if unknown:
            raise DataError(f"{source}: joint errors of unknown kind {unknown}")
        return cls(robot, models, tuple(terms), np.array(weights))


def _model(name: str, section, source: str):
    """A joint error model from its document section."""
    if not isinstance(section, dict):
        raise DataError(f"{source}: joint error model {name!r} needs its settings")
    if name == "harmonic":
        order = section.get("order")
        if order not in (1, 2):
            raise DataError(f"{source}: harmonic order must be 1 or 2, not {order!r}")
        return Harmonic(order)
    payload = section.get("payload")
    try:
        return Compliance(Payload(float(payload["mass"]), tuple(float(v) for v in payload["point"]),
                                  bool(payload.get("per_row", False))))
    except (TypeError, KeyError, ValueError):
        raise DataError(f"{source}: compliance needs its payload (mass [kg], point [m])") from None


#: Readers of the joint-correction documents, by their ``kind``: one entry per correction model.
_READERS = {
    "none": lambda document, robot, source: NoCorrection(),
    "joint-errors": JointErrorCorrection.from_document,
}


def correction_from_document(document: dict, robot, source: str) -> JointCorrection:
    """The correction that :meth:`JointCorrection.as_document` wrote (``{"kind": ...}``), for ``robot``.

    Raises:
        DataError: The kind is unknown (a file from a newer pincal, or edited), or the document is damaged.
    """
    kind = document.get("kind") if isinstance(document, dict) else None
    reader = _READERS.get(kind)
    if reader is None:
        raise DataError(f"{source}: joint correction of unknown kind {kind!r} (known: {', '.join(sorted(_READERS))})")
    return reader(document, robot, source)
