"""Robust losses: measurements far off the model count less, and are named.

Each measured point (the 3 residuals of a marker, or the 6 of a pose) is one
group with norm ``s`` (in units of its stated noise). With the threshold
``t`` the loss of a group is ``t^2 rho(s^2 / t^2)``: Huber's
(``rho(z) = z`` up to 1, then ``2 sqrt(z) - 1``) or Cauchy's
(``rho(z) = log(1 + z)``). The solve is iteratively reweighted: each
linearisation scales a group's rows by ``sqrt(rho'(z))``.

The threshold is ``k`` times the median group norm at the start of a solve,
so it follows the data whatever noise was stated; the last stage is solved
again with the threshold of its own solution until the outlier set settles.
"""

from __future__ import annotations

import numpy as np

from pincal.records import dataclass
from pincal.fit.solver import stack_blocks


@dataclass(frozen=True)
class RobustLoss:
    """A robust loss and its threshold factor.

    Attributes:
        kind: ``"huber"`` or ``"cauchy"``.
        factor: The threshold is this many times the median group norm.
    """

    kind: str = "cauchy"
    factor: float = 3.0

    def __post_init__(self) -> None:
        if self.kind not in ("huber", "cauchy"):
            raise ValueError(f"robust loss must be 'huber' or 'cauchy', not {self.kind!r}")

    def rho(self, z: np.ndarray) -> np.ndarray:
        if self.kind == "huber":
            return np.where(z <= 1.0, z, 2.0 * np.sqrt(np.maximum(z, 1.0)) - 1.0)
        return np.log1p(z)

    def weight(self, z: np.ndarray) -> np.ndarray:
        """rho'(z): the factor on a group's squared residual in the linearisation."""
        if self.kind == "huber":
            return np.where(z <= 1.0, 1.0, 1.0 / np.sqrt(np.maximum(z, 1.0)))
        return 1.0 / (1.0 + z)


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
class RobustProblem:
    """A calibration problem whose measurement groups pass through a robust loss.

    Attributes:
        problem: The plain problem (its prior, if any, stays quadratic).
        loss: The robust loss.
        threshold: Group norm (in noise units) where the loss starts to bend.
    """

    problem: object
    loss: RobustLoss
    threshold: float

    @classmethod
    def at(cls, problem, loss: RobustLoss, phi: np.ndarray) -> "RobustProblem":
        """The robust problem with its threshold set from the residuals at ``phi``."""
        norms = np.concatenate([_norms(m, m.compute_error(problem.param, phi)) for m in problem.measurements])
        return cls(problem, loss, max(loss.factor * float(np.median(norms)), 1e-12))

    @property
    def param(self):
        return self.problem.param

    @property
    def measurements(self):
        return self.problem.measurements

    @property
    def prior(self):
        return self.problem.prior

    @property
    def n_residuals(self) -> int:
        return self.problem.n_residuals

    def compute_error(self, phi: np.ndarray) -> np.ndarray:
        """Residuals whose half squared norm is the robust cost."""
        parts = []
        for m in self.measurements:
            r = m.compute_error(self.param, phi)
            z = _norms(m, r) ** 2 / self.threshold**2
            factor = np.sqrt(self.loss.rho(z) / np.maximum(z, 1e-300))
            parts.append(_scale_groups(m, r, np.where(z > 0, factor, 1.0)))
        parts += [k.compute_error(self.param, phi) for k in self.problem.known]
        if self.prior is not None:
            parts.append(self.prior.compute_error(self.param, phi))
        return np.concatenate(parts)

    def linearize(self, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Reweighted residuals and Jacobian (IRLS)."""
        return stack_blocks(self.linearize_blocks(phi))

    def linearize_blocks(self, phi: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """Reweighted residuals and Jacobian of each residual block (IRLS)."""
        blocks = []
        for m in self.measurements:
            r, j = m.linearize(self.param, phi)
            w = np.sqrt(self.loss.weight(_norms(m, r) ** 2 / self.threshold**2))
            blocks.append((_scale_groups(m, r, w), _scale_groups(m, j, w)))
        blocks += [k.linearize(self.param, phi) for k in self.problem.known]
        if self.prior is not None:
            blocks.append(self.prior.linearize(self.param, phi))
        return blocks

    def linearize_split(self, phi: np.ndarray) -> list:
        """Reweighted split Jacobians (:mod:`pincal.fit.local_blocks`) of each residual block (IRLS)."""
        from pincal.fit.problem import split_of

        problem, blocks = self.problem, []
        for m in self.measurements:
            split = split_of(m, self.param, phi, problem.local)
            w = np.sqrt(self.loss.weight(_norms(m, split.residual) ** 2 / self.threshold**2))
            blocks.append(split.scaled(np.repeat(w, m.group_size)))
        blocks += [split_of(b, self.param, phi, problem.local) for b in problem.blocks[len(self.measurements):]]
        return blocks

    @property
    def local(self):
        return self.problem.local

    def measurement_jacobian(self, phi: np.ndarray):
        return self.problem.measurement_jacobian(phi)

    def measurement_split(self, phi: np.ndarray):
        return self.problem.measurement_split(phi)

    def retract(self, phi: np.ndarray, delta: np.ndarray) -> np.ndarray:
        return self.problem.retract(phi, delta)

    def outliers(self, phi: np.ndarray) -> list[np.ndarray]:
        """Per measurement model, the rows holding a group beyond the threshold."""
        out = []
        for m in self.measurements:
            beyond = _norms(m, m.compute_error(self.param, phi)) > self.threshold
            out.append(np.unique(m.group_rows()[beyond]))
        return out


def inlier_residuals(problem: RobustProblem, phi: np.ndarray) -> np.ndarray:
    """The plain measurement residuals at ``phi`` of the groups within the loss's threshold.

    What the noise is estimated from: an outlier's residual, even bent by the
    loss, would inflate the estimate (and the covariance and predicted accuracy with it).
    """
    parts = []
    for model in problem.measurements:
        residual = model.compute_error(problem.param, phi)
        kept = _norms(model, residual) <= problem.threshold
        parts.append(residual.reshape(-1, model.group_size)[kept].reshape(-1))
    return np.concatenate(parts)


def _norms(model, residual: np.ndarray) -> np.ndarray:
    return np.linalg.norm(residual.reshape(-1, model.group_size), axis=1)


def _scale_groups(model, values: np.ndarray, factors: np.ndarray) -> np.ndarray:
    shaped = values.reshape(-1, model.group_size, *values.shape[1:])
    scaled = shaped * factors.reshape((-1, 1) + (1,) * (values.ndim - 1))
    return scaled.reshape(values.shape)
