"""The torque equations of a set of samples, kept as each joint's triangular factor.

Joint ``j``'s rows ``tau_j = Y_j theta`` over many samples are reduced, block
by block, to the upper triangular ``F_j`` of the QR decomposition of
``[Y_j  tau_j]``: for every ``theta``,

    sum over the rows of (Y_j theta - tau_j)^2  =  |F_j [theta; -1]|^2,

so a fit, its residuals per joint, a weighting per joint and a comparison
of parameter sets need only the ``F_j`` (a few hundred numbers squared),
however long the recording; the regressor is built once, in bounded
memory. Only the columns that can be nonzero in joint ``j``'s rows (its
:meth:`~pincal.dynamics.regressor.TorqueRegressor.support`) are kept.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import qr

from pincal.records import dataclass
from pincal.dynamics.recording import Payload
from pincal.dynamics.regressor import TorqueRegressor
from pincal.dynamics.signals import Motion


@dataclass(frozen=True, eq=False)
class Equations:
    """Per joint: the support columns, the triangular factor of ``[Y_j tau_j]`` and the row count.

    Attributes:
        n_parameters: Columns of the full model.
        supports: Per joint, the column indices its factor covers.
        factors: Per joint, the (s + 1, s + 1) upper triangular factor (s = its support's size).
        counts: (n,) rows per joint (0 for a joint whose torque is not used).
    """

    n_parameters: int
    supports: tuple[np.ndarray, ...]
    factors: tuple[np.ndarray, ...]
    counts: np.ndarray

    @classmethod
    def empty(cls, regressor: TorqueRegressor) -> "Equations":
        supports = tuple(regressor.support(j) for j in range(regressor.n_joints))
        factors = tuple(np.zeros((0, len(s) + 1)) for s in supports)
        return cls(regressor.n_parameters, supports, factors, np.zeros(regressor.n_joints, dtype=int))

    @classmethod
    def build(cls, regressor: TorqueRegressor, motion: Motion, usable: np.ndarray,
              payload: Payload | None = None) -> "Equations":
        """The equations of ``motion``'s samples for the joints marked ``usable``."""
        equations = cls.empty(regressor)
        target = motion.torques - regressor.known_torques(motion, payload)
        start = 0
        for block in regressor.blocks(motion, payload):
            rows = slice(start, start + len(block))
            equations = equations._added(block, target[rows], usable)
            start += len(block)
        return equations

    @classmethod
    def from_blocks(cls, regressor: TorqueRegressor, blocks, usable: np.ndarray) -> "Equations":
        """The equations of ``(Y, target)`` blocks (:func:`pincal.dynamics.fit_rows.fit_blocks`)."""
        equations = cls.empty(regressor)
        for block, target in blocks:
            equations = equations._added(block, target, usable)
        return equations

    def _added(self, block: np.ndarray, target: np.ndarray, usable: np.ndarray) -> "Equations":
        factors = list(self.factors)
        counts = self.counts.copy()
        for j, support in enumerate(self.supports):
            if not usable[j]:
                continue
            rows = np.column_stack([block[:, j, support], target[:, j]])
            factors[j] = _triangular(np.vstack([factors[j], rows]))
            counts[j] += len(rows)
        return Equations(self.n_parameters, self.supports, tuple(factors), counts)

    def combined(self, other: "Equations") -> "Equations":
        """The equations of both sample sets."""
        factors = tuple(_triangular(np.vstack([a, b])) for a, b in zip(self.factors, other.factors))
        return Equations(self.n_parameters, self.supports, factors, self.counts + other.counts)

    @property
    def n_joints(self) -> int:
        return len(self.counts)

    def residual_squares(self, theta: np.ndarray) -> np.ndarray:
        """(n,) sum over each joint's rows of (Y_j theta - tau_j)^2 [N^2 m^2]."""
        out = np.zeros(self.n_joints)
        for j, (support, factor) in enumerate(zip(self.supports, self.factors)):
            if len(factor):
                out[j] = float(np.sum((factor @ np.append(theta[support], -1.0)) ** 2))
        return out

    def rms(self, theta: np.ndarray) -> np.ndarray:
        """(n,) RMS residual per joint [N m] (NaN for a joint without rows)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.sqrt(self.residual_squares(theta) / self.counts)

    def signal_rms(self) -> np.ndarray:
        """(n,) RMS of each joint's target torque [N m] (NaN without rows)."""
        return self.rms(np.zeros(self.n_parameters))

    def system(self, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(R, z)``, upper triangular, with ``|R theta - z|^2 + const = sum_j w_j^2 |Y_j theta - tau_j|^2``."""
        p = self.n_parameters
        rows = []
        for j, (support, factor) in enumerate(zip(self.supports, self.factors)):
            if not len(factor) or weights[j] == 0.0:
                continue
            full = np.zeros((len(factor), p + 1))
            full[:, support] = factor[:, :-1]
            full[:, p] = factor[:, -1]
            rows.append(weights[j] * full)
        stacked = _triangular(np.vstack(rows)) if rows else np.zeros((0, p + 1))
        stacked = stacked[:p] if len(stacked) > p else stacked
        return stacked[:, :p], stacked[:, p]

    def design(self, weights: np.ndarray) -> np.ndarray:
        """(rows, p) the weighted design matrix in triangular form (for rank and base-parameter analysis)."""
        return self.system(weights)[0]


def _triangular(rows: np.ndarray) -> np.ndarray:
    """The upper triangular factor of ``rows`` (at most as many rows as columns)."""
    if len(rows) <= rows.shape[1] and np.allclose(np.tril(rows, -1), 0.0):
        return rows
    factor = qr(rows, mode="r", check_finite=False)[0]
    return factor[: min(rows.shape)]
