"""A calibration problem: measurement models (and a prior) over one parametrisation."""

from __future__ import annotations

from dataclasses import field

import numpy as np

from pincal.records import dataclass
from pincal.model.parametrisation import Parametrisation
from pincal.fit.local_blocks import LocalFamily, SplitJacobian
from pincal.fit.prior import Prior
from pincal.fit.solver import stack_blocks


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
class CalibrationProblem:
    """Residual blocks over the parameters of one robot.

    Attributes:
        param: The parametrisation (joint, base and tool blocks).
        measurements: The measurement models, each weighted by its own noise.
        prior: Optional prior on the joint parameters (an extra residual block).
        known: Known facts that are not rows (distances between fixed points).
        local: Blocks eliminated from the normal equations (many markers, planes or points), or None:
            the solver, identifiability and covariance then work on :meth:`linearize_split`.
    """

    param: Parametrisation
    measurements: tuple
    prior: Prior | None = None
    known: tuple = ()
    local: LocalFamily | None = None
    _last_split: list = field(default_factory=list, init=False, repr=False, compare=False)
    _last_dense: list = field(default_factory=list, init=False, repr=False, compare=False)

    @property
    def blocks(self) -> tuple:
        return self.measurements + self.known + ((self.prior,) if self.prior is not None else ())

    @property
    def n_residuals(self) -> int:
        """Residuals of the measurements (the prior's excluded)."""
        return sum(m.n_residuals for m in self.measurements)

    def compute_error(self, phi: np.ndarray) -> np.ndarray:
        """Stacked weighted residuals (measured - predicted) / sigma."""
        return np.concatenate([b.compute_error(self.param, phi) for b in self.blocks])

    def linearize(self, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Stacked weighted residuals and Jacobian of the prediction."""
        return stack_blocks(self.linearize_blocks(phi))

    def linearize_blocks(self, phi: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """Weighted residuals and Jacobian of each residual block (the solver sums their normal equations).

        The last one is kept, read-only: a stage's identifiability and its
        solver's first step linearise at the same point, and so do the
        solver's last step and the result's covariance.
        """
        last = self._last_dense
        if last and np.array_equal(last[0], phi):
            return last[1]
        blocks = [b.linearize(self.param, phi) for b in self.blocks]
        for residual, jacobian in blocks:
            residual.setflags(write=False)
            jacobian.setflags(write=False)
        last[:] = [phi.copy(), blocks]
        return blocks

    def measurement_jacobian(self, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residuals and Jacobian of the measurements and known facts, without the prior (for identifiability)."""
        return stack_blocks(self.linearize_blocks(phi)[: len(self.measurements) + len(self.known)])

    def linearize_split(self, phi: np.ndarray) -> list[SplitJacobian]:
        """Each residual block's Jacobian with the local family's columns kept apart (prior included).

        The last one is kept: identifiability and the solver's first step linearise at the same point.
        """
        last = self._last_split
        if last and np.array_equal(last[0], phi):
            return last[1]
        splits = [split_of(b, self.param, phi, self.local) for b in self.blocks]
        last[:] = [phi.copy(), splits]
        return splits

    def forget_linearization(self) -> None:
        """Let the last linearisations go (a finished fit's result holds its problem, not those)."""
        self._last_split.clear()
        self._last_dense.clear()

    def measurement_split(self, phi: np.ndarray) -> list[SplitJacobian]:
        """The same without the prior (for identifiability)."""
        return self.linearize_split(phi)[: len(self.measurements) + len(self.known)]

    def retract(self, phi: np.ndarray, delta: np.ndarray) -> np.ndarray:
        return self.param.retract(phi, delta)


def split_of(block, param: Parametrisation, phi: np.ndarray, family: LocalFamily) -> SplitJacobian:
    """A residual block's split Jacobian: its own (markers of measured positions) or cut from its dense one.

    Raises:
        NotLocal: A residual touches two of the family's blocks.
    """
    own = getattr(block, "linearize_split", None) if family.kind == "tool" else None
    raw = own(param, phi) if own is not None else None
    if raw is not None:
        return SplitJacobian.from_raw(raw, family)
    residual, jacobian = block.linearize(param, phi)
    return SplitJacobian.from_dense(residual, jacobian, family)

