"""A calibration problem: measurement models stacked over one parametrisation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pincal.measurements import PositionMeasurements
from pincal.parametrisation import Parametrisation


@dataclass(frozen=True)
class CalibrationProblem:
    """Residual blocks (measurement models) over the parameters of one robot.

    Attributes:
        param: The parametrisation (joint, base and tool blocks).
        measurements: The measurement models, each weighted by its own noise.
    """

    param: Parametrisation
    measurements: tuple[PositionMeasurements, ...]

    @property
    def n_residuals(self) -> int:
        return sum(m.n_residuals for m in self.measurements)

    def compute_error(self, phi: np.ndarray) -> np.ndarray:
        """Stacked weighted residuals (measured - predicted) / sigma."""
        return np.concatenate([m.compute_error(self.param, phi) for m in self.measurements])

    def linearize(self, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Stacked weighted residuals and Jacobian of the prediction."""
        blocks = [m.linearize(self.param, phi) for m in self.measurements]
        return np.concatenate([b[0] for b in blocks]), np.vstack([b[1] for b in blocks])

    def retract(self, phi: np.ndarray, delta: np.ndarray) -> np.ndarray:
        return self.param.retract(phi, delta)
