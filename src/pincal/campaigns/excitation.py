"""How well a trajectory excites the base parameters, and the optimiser's variables.

The criterion is that of the base regressor ``W``: the columns of the regressor
(:class:`pincal.dynamics.regressor.TorqueRegressor`, drive terms included) that
carry the chain's structural base parameters
(:func:`pincal.dynamics.structure.structural_base_parameters`), stacked over the
samples and each scaled to unit norm:

- ``cond``: its condition number ``s_max / s_min`` (minimised as its logarithm);
- ``logdet``: ``log det(W^T W) = 2 sum log s_i`` (D-optimality; maximised). With unit columns it is at most
  0, reached by orthogonal columns.

Both are those of :func:`pincal.dynamics.structure.base_regressor_condition` (same columns, same scaling).

The variables of a Fourier trajectory of ``H`` harmonics, per joint (``2 H``): the sine and cosine
coefficients in coordinates of the subspaces that keep the robot at rest at the period's ends (``H - 1``
each: ``sum_l a_l = 0``, ``sum_l l b_l = 0`` hold for every value), an amplitude ``1 / (1 + exp(-u))``
times the largest the limits allow, and where the motion lies in the joint's range, ``tanh(s)`` of the room
it leaves at either end (:func:`pincal.dynamics.trajectory.fitted_trajectory`). Every value of
the variables is a trajectory inside the position, velocity and acceleration limits; what remains to
constrain is the torque, the workspace and self-collision.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import null_space, qr

from pincal.records import dataclass
from pincal.dynamics.base_parameters import BaseParameters
from pincal.dynamics.regressor import TorqueRegressor
from pincal.dynamics.signals import Motion
from pincal.dynamics.trajectory import FourierTrajectory, JointLimits, fitted_trajectory

CRITERIA = ("cond", "logdet")
#: Samples per block of the regressor.
BLOCK = 2048
#: The amplitude variable of a trajectory at (nearly) its largest amplitude: 1 / (1 + e^-4) = 98.2%.
FULL_AMPLITUDE = 4.0


@dataclass(frozen=True)
class Figures:
    """A trajectory's excitation: the base regressor's condition number and ``log det(W^T W)`` (unit columns)."""

    condition_number: float
    log_determinant: float

    def objective(self, criterion: str) -> float:
        """What the optimiser minimises: ``log cond``, or ``-log det``."""
        return float(np.log(self.condition_number)) if criterion == "cond" else -self.log_determinant


class Excitation:
    """The criterion of trajectories on one chain (see the module's docstring)."""

    def __init__(self, regressor: TorqueRegressor, base: BaseParameters) -> None:
        self.regressor = regressor
        self.base = base

    def figures(self, trajectory, times: np.ndarray, fast: bool = False) -> Figures:
        """The figures of ``trajectory`` (anything with ``at``) sampled at ``times`` [s].

        The base columns are reduced block by block to the triangular factor ``R`` of their QR decomposition
        (``Y = Q R``: the same column norms and, once they are scaled, the same singular values), so any
        number of samples fits in memory. ``fast``: the samples in one block, and the eigenvalues of
        ``W^T W`` instead of the singular values of ``W`` (several times faster; the same to about 1e-16
        times the square of the condition number: the optimiser's)."""
        base = self.base.base
        if fast:
            columns = self._columns(trajectory, times)
            norms = np.linalg.norm(columns, axis=0)
            if not np.all(norms > 0):
                return Figures(float("inf"), float("-inf"))
            squares = np.linalg.eigvalsh((columns / norms).T @ (columns / norms))[::-1]
            return _figures(np.sqrt(np.maximum(squares, 0.0)))
        factor = np.zeros((0, len(base)))
        for start in range(0, len(times), BLOCK):
            rows = np.vstack([factor, self._columns(trajectory, times[start:start + BLOCK])])
            factor = qr(rows, mode="r", check_finite=False)[0][:len(base)]
        norms = np.linalg.norm(factor, axis=0)
        if not np.all(norms > 0):
            return Figures(float("inf"), float("-inf"))
        return _figures(np.linalg.svd(factor / norms, compute_uv=False))

    def _columns(self, trajectory, times: np.ndarray) -> np.ndarray:
        q, qd, qdd = trajectory.at(times)
        motion = Motion(times, q, qd, qdd, np.zeros(q.shape))
        return self.regressor.matrix(motion).reshape(-1, self.regressor.n_parameters)[:, self.base.base]


def _figures(singular: np.ndarray) -> Figures:
    if not singular[-1] > 0:
        return Figures(float("inf"), float("-inf"))
    return Figures(float(singular[0] / singular[-1]), float(2.0 * np.sum(np.log(singular))))


@dataclass(frozen=True, eq=False)
class ShapeSpace:
    """Fourier trajectories of one chain, period and duration as a vector of variables (module docstring).

    Attributes:
        joint_names: The chain joints.
        harmonics: ``H``.
        period: [s].
        duration: [s], a whole number of periods.
        limits: What every trajectory of the space stays within.
    """

    joint_names: tuple[str, ...]
    harmonics: int
    period: float
    duration: float
    limits: JointLimits

    def __post_init__(self) -> None:
        orders = np.arange(1, self.harmonics + 1, dtype=float)
        object.__setattr__(self, "_sine_basis", null_space(np.ones((1, self.harmonics))))  # (H, H - 1)
        object.__setattr__(self, "_cosine_basis", null_space(orders[None, :]))

    @property
    def per_joint(self) -> int:
        return 2 * self.harmonics

    @property
    def size(self) -> int:
        return len(self.joint_names) * self.per_joint

    def trajectory(self, x: np.ndarray) -> FourierTrajectory:
        """The trajectory of variables ``x`` (size,)."""
        h = self.harmonics - 1
        blocks = np.asarray(x, float).reshape(len(self.joint_names), self.per_joint)
        sine = blocks[:, :h] @ self._sine_basis.T
        cosine = blocks[:, h:2 * h] @ self._cosine_basis.T
        amplitude = 1.0 / (1.0 + np.exp(-blocks[:, -2]))
        return fitted_trajectory(self.joint_names, sine, cosine, self.limits, self.period, self.duration, amplitude,
                                 np.tanh(blocks[:, -1]))

    def variables(self, trajectory: FourierTrajectory) -> np.ndarray:
        """Variables whose trajectory has the shape of ``trajectory`` (at rest at its ends) and lies where it
        does in the joints' ranges, at 98% of the largest amplitude."""
        sine = trajectory.sine @ self._sine_basis
        cosine = trajectory.cosine @ self._cosine_basis
        low, high, _, _ = trajectory.extremes()
        room = np.maximum(self.limits.upper - self.limits.lower - (high - low), 1e-12) / 2
        where = ((low + high) / 2 - (self.limits.lower + self.limits.upper) / 2) / room
        amplitude = np.full(len(self.joint_names), FULL_AMPLITUDE)
        return np.hstack([sine, cosine, amplitude[:, None], np.arctanh(np.clip(where, -0.99, 0.99))[:, None]]).ravel()
