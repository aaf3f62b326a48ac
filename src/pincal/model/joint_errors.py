r"""Joint errors beyond geometry: corrections of the joint reading that depend on the configuration.

Geometry and encoder offsets leave, on real robots, errors that follow the
configuration: encoder eccentricity and gear transmission error (a harmonic
of the joint's own reading), and the joints giving way under gravity
(compliance). Each is a correction of the joint reading,

.. math::

    \theta_j = q_j + o_j + \sum_t w_t \, f_t(q)

(``q`` the reading, ``o`` the encoder offset, ``w_t`` a weight, ``f_t`` its
feature), so a weight's Jacobian column is its joint's offset column times
its feature. The features depend on the readings only (not on the
parameters): a measurement set computes them once.

Models (each a frozen class with ``terms`` and ``features``; more of the same
shape, such as backlash sign terms or thermal drift, fit the same surface):

* :class:`Harmonic`: ``sin(h q_j)``, ``cos(h q_j)`` for ``h = 1 .. order`` on
  every revolute chain joint; weights in [rad].
* :class:`Compliance`: ``tau_j(q)``, the torque that gravity exerts on joint
  ``j`` [N m] (minus Pinocchio's ``computeGeneralizedGravity``, which is the
  torque that holds against it), from the nominal URDF's inertias plus a
  payload, gravity along ``-z`` of the URDF root; one weight per revolute
  joint that gravity loads, the torsional compliance [rad/(N m)], physical
  when non-negative (the joint gives way in the direction gravity pulls).
  Prismatic joints get no terms.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Protocol

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.errors import DataError, RobotError
from pincal.reuse import Memo, content_key
from pincal.model.robot import Robot

#: Configurations (seeded, within the limits) over which a feature's typical size is taken.
SCALE_CONFIGURATIONS = 256
#: A joint whose gravity torque stays below this fraction of the largest joint's has no compliance term.
UNLOADED = 1e-6


@dataclass(frozen=True)
class ErrorTerm:
    """One weight of a joint error model.

    Attributes:
        joint: Chain index of the joint it corrects.
        model: The model's name (``"harmonic"``, ``"compliance"``).
        kind: The parameter kind, e.g. ``"harmonic.sin1"``, ``"compliance"``.
        unit: Unit of the weight (``"rad"``, ``"rad/(N m)"``).
        scale: RMS of the feature over the workspace (1/sqrt(2) for harmonics,
            [N m] for compliance): a weight of ``a / scale`` moves the joint by ``a`` [rad] RMS.
        lower: Lowest physical value of the weight (compliances: 0).
        width: The prior's width for this model [rad]: the standard deviation of
            the deflection the weight brings (harmonics: the coefficient; compliance:
            the RMS deflection over the workspace); None: the prior's own default.
    """

    joint: int
    model: str
    kind: str
    unit: str
    scale: float
    lower: float = -np.inf
    width: float | None = None


class JointErrorModel(Protocol):
    """The surface of a joint error model: its terms on a robot and their features at N rows."""

    name: str

    def terms(self, robot: Robot) -> tuple[ErrorTerm, ...]: ...

    def features(self, robot: Robot, terms: tuple[ErrorTerm, ...], joint_positions: np.ndarray,
                 payload: np.ndarray | None = None) -> np.ndarray:
        """(T, N) the feature of each of ``terms`` (this model's, from :meth:`terms`) at (N, n) readings.

        ``payload``: (N,) mass per row [kg] where the data gives one (else the model's own).
        """
        ...

    def as_document(self) -> dict: ...


@dataclass(frozen=True)
class Harmonic:
    """Harmonics of each revolute joint's own reading: ``sum_h s_h sin(h q) + c_h cos(h q)`` [rad].

    Attributes:
        order: Highest harmonic (1: ``sin q, cos q``; 2: also ``sin 2q, cos 2q``).
        width: Prior standard deviation of each coefficient [rad] (None: the prior's ``harmonic``).
    """

    order: int = 1
    width: float | None = None
    name = "harmonic"

    def __post_init__(self) -> None:
        if self.order not in (1, 2):
            raise ValueError(f"harmonic order must be 1 or 2, not {self.order}")
        _check_width(self.width)

    def terms(self, robot: Robot) -> tuple[ErrorTerm, ...]:
        scale = float(np.sqrt(0.5))
        return tuple(
            ErrorTerm(k, self.name, f"{self.name}.{f}{h}", "rad", scale, width=self.width)
            for k, joint in enumerate(robot.chain) if not joint.prismatic
            for h in range(1, self.order + 1) for f in ("sin", "cos")
        )

    def features(self, robot: Robot, terms: tuple[ErrorTerm, ...], joint_positions: np.ndarray,
                 payload: np.ndarray | None = None) -> np.ndarray:
        q = np.atleast_2d(np.asarray(joint_positions, dtype=float)).T  # (n, N)
        out = np.empty((len(terms), q.shape[1]))
        for i, term in enumerate(terms):
            function, harmonic = _HARMONIC_FEATURES[term.kind.removeprefix(f"{self.name}.")]
            out[i] = function(harmonic * q[term.joint])
        return out

    def as_document(self) -> dict:
        document = {"order": self.order,
                    "features": [f"{f}({h} q)" if h > 1 else f"{f}(q)" for h in range(1, self.order + 1)
                                 for f in ("sin", "cos")]}
        if self.width is not None:
            document["prior_width"] = self.width
        return document


#: Each harmonic kind's function and multiple of the reading.
_HARMONIC_FEATURES = {f"{name}{h}": (function, h) for h in (1, 2) for name, function in (("sin", np.sin), ("cos", np.cos))}


@dataclass(frozen=True)
class Payload:
    """A point mass carried on the tool.

    Attributes:
        mass: Its mass [kg]; with ``per_row``, the mass used where no row gives one.
        point: Where it sits, in the tool frame [m].
        per_row: Each row's mass comes from the data (a ``payload`` column).
    """

    mass: float = 0.0
    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    per_row: bool = False

    def __post_init__(self) -> None:
        if not (np.isfinite(self.mass) and self.mass >= 0.0):
            raise DataError(f"the payload mass must be a non-negative number of kilograms, not {self.mass}")
        if len(self.point) != 3 or not np.all(np.isfinite(self.point)):
            raise DataError(f"the payload point must be three finite numbers [m], not {self.point}")

    def as_document(self) -> dict:
        return {"mass": self.mass, "point": [float(v) for v in self.point], "frame": "tool frame",
                "per_row": self.per_row}


@dataclass(frozen=True)
class Compliance:
    """Torsional compliance of each revolute joint times the gravity torque on it: ``C_j tau_j(q)`` [rad].

    Attributes:
        payload: The payload on the tool (none by default).
        width: Prior standard deviation of each joint's RMS deflection under gravity over the
            workspace [rad] (None: the prior's ``deflection``).
    """

    payload: Payload = Payload()
    width: float | None = None
    name = "compliance"

    def __post_init__(self) -> None:
        _check_width(self.width)

    def terms(self, robot: Robot) -> tuple[ErrorTerm, ...]:
        check_inertias(robot)
        scale = _gravity_scale(robot, float(self.payload.mass), tuple(float(v) for v in self.payload.point))
        loaded = scale > UNLOADED * scale.max() if scale.max() > 0 else np.zeros(len(scale), bool)
        return tuple(
            ErrorTerm(k, self.name, self.name, "rad/(N m)", float(scale[k]), lower=0.0, width=self.width)
            for k, joint in enumerate(robot.chain) if not joint.prismatic and loaded[k]
        )

    def features(self, robot: Robot, terms: tuple[ErrorTerm, ...], joint_positions: np.ndarray,
                 payload: np.ndarray | None = None) -> np.ndarray:
        return self.torques(robot, joint_positions, payload)[[t.joint for t in terms]]

    def torques(self, robot: Robot, joint_positions: np.ndarray, payload: np.ndarray | None = None) -> np.ndarray:
        """(n, N) torque [N m] (force [N] on prismatic joints) that gravity exerts on each chain joint."""
        readings = np.atleast_2d(np.asarray(joint_positions, dtype=float))
        if payload is None:
            return -_gravity_at(robot, readings, self.payload.mass, self.payload.point)
        masses = np.asarray(payload, dtype=float)
        bare = _gravity_at(robot, readings, 0.0, self.payload.point)
        unit = _gravity_at(robot, readings, 1.0, self.payload.point) - bare
        return -(bare + unit * masses)

    def as_document(self) -> dict:
        document = {"payload": self.payload.as_document(), "gravity": [0.0, 0.0, -9.81],
                    "torque": "torque gravity exerts on the joint [N m] (minus Pinocchio's computeGeneralizedGravity) "
                    "at the reading, nominal URDF inertias plus the payload"}
        if self.width is not None:
            document["prior_width"] = self.width
        return document


def _check_width(width: float | None) -> None:
    if width is not None and not (np.isfinite(width) and width > 0.0):
        raise ValueError(f"a joint error model's prior width must be a positive number of radians, not {width}")


def check_inertias(robot: Robot) -> None:
    """Raise if the URDF gives the chain's links no mass (gravity torques cannot be computed)."""
    if sum(robot.chain_model.inertias[j.index].mass for j in robot.chain) <= 0.0:
        raise RobotError(
            f"{robot.urdf_path.name} carries no inertias (<inertial> with a mass) on the links of the chain to "
            f"{robot.tool_frame}: the compliance model needs the gravity torques they give"
        )


def has_inertias(robot: Robot) -> bool:
    """Whether the chain's links have mass (the compliance model can be used)."""
    try:
        check_inertias(robot)
    except RobotError:
        return False
    return True


@lru_cache(maxsize=8)  # every width of a prior ladder asks again (256 Pinocchio calls each)
def _gravity_scale(robot: Robot, mass: float, point: tuple[float, float, float]) -> np.ndarray:
    """(n,) RMS gravity torque on each chain joint over the workspace (seeded random configurations), read only."""
    sample = robot.random_joint_positions(SCALE_CONFIGURATIONS, np.random.default_rng(0), margin=0.05)
    scale = np.sqrt(np.mean(_gravity(robot, sample, mass, point) ** 2, axis=1))
    scale.flags.writeable = False
    return scale


#: The last gravity torques computed at a data set's rows, by robot, payload and rows.
_GRAVITY_AT = Memo(16)


def _gravity_at(robot: Robot, readings: np.ndarray, mass: float, point) -> np.ndarray:
    """:func:`_gravity`, kept for the last few sets of rows (read only): every candidate and width of a model
    choice, and each of their folds, asks again at the same rows."""
    key = (id(robot), float(mass), tuple(float(v) for v in point), content_key(readings))

    def computed():
        torques = _gravity(robot, readings, mass, point)
        torques.flags.writeable = False
        return robot, torques  # the robot kept alive with them: its id cannot be reused meanwhile

    return _GRAVITY_AT.get(key, computed)[1]


def _gravity(robot: Robot, readings: np.ndarray, mass: float, point) -> np.ndarray:
    """(n, N) Pinocchio's generalised gravity of the chain at the readings, with a point mass on the tool."""
    model = pin.Model(robot.chain_model)
    if mass > 0.0:
        joint = robot.chain[-1].index
        lever = robot.tool_in_last_joint.act(np.asarray(point, dtype=float))
        model.inertias[joint] = model.inertias[joint] + pin.Inertia(mass, lever, np.zeros((3, 3)))
    data = model.createData()
    columns = [model.idx_vs[j.index] for j in robot.chain]
    out = np.empty((len(readings), model.nv))
    for i, q in enumerate(robot.configuration(readings)):
        out[i] = pin.computeGeneralizedGravity(model, data, q)
    return np.ascontiguousarray(out[:, columns].T)


def model_terms(robot: Robot, models: tuple[JointErrorModel, ...]) -> tuple[ErrorTerm, ...]:
    """The terms of several models, model after model."""
    names = [m.name for m in models]
    if len(set(names)) != len(names):
        raise ValueError(f"each joint error model may be given once, not {names}")
    return tuple(t for m in models for t in m.terms(robot))


def model_features(robot: Robot, models, terms: tuple[ErrorTerm, ...], joint_positions: np.ndarray,
                   payload: np.ndarray | None = None) -> np.ndarray:
    """(T, N) the features of ``terms`` (of ``models``, model after model) at the readings."""
    n_rows = len(np.atleast_2d(joint_positions))
    parts = []
    for model in models:
        own = tuple(t for t in terms if t.model == model.name)
        if own:
            parts.append(model.features(robot, own, joint_positions, payload))
    return np.concatenate(parts) if parts else np.zeros((0, n_rows))


__all__ = ["Compliance", "ErrorTerm", "Harmonic", "JointErrorModel", "Payload", "check_inertias", "has_inertias",
           "model_features", "model_terms"]
