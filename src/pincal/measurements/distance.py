r"""Distances between two measured points (ball bar, a gauge of known length).

Row ``i`` says that marker ``k``'s point at configuration ``a_i`` and at
configuration ``b_i`` are ``L_i`` apart. The residual is
:math:`(L_i - |m(a_i) - m(b_i)|) / \sigma`. Distances fix the scale but
not the measurement frame (the base block is left unidentified).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from pincal.records import dataclass
from pincal.measurements.position import PositionMeasurements
from pincal.measurements.scalar import OneResidualPerRow, unmeasured_points
from pincal.model.parametrisation import Parametrisation


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
class DistanceMeasurements(OneResidualPerRow):
    """Measured distances between pairs of tool points.

    Attributes:
        joint_positions_a: (N, n) first configuration of each pair.
        joint_positions_b: (N, n) second configuration of each pair.
        lengths: (N,) measured distances [m].
        sigma: Standard deviation of a distance [m].
        marker: Index of the marker point (0 = marker 1).
        session: The session the rows belong to (distances see no measurement frame).
    """

    joint_positions_a: np.ndarray
    joint_positions_b: np.ndarray
    lengths: np.ndarray
    sigma: float = 1e-5
    marker: int = 0
    session: str = ""

    @property
    def joint_positions(self) -> np.ndarray:
        """Both ends' configurations, stacked (for the closed-form start)."""
        return np.vstack([self.joint_positions_a, self.joint_positions_b])

    @property
    def n_rows(self) -> int:
        return self.lengths.shape[0]

    def subset(self, rows: np.ndarray) -> "DistanceMeasurements":
        return replace(
            self, joint_positions_a=self.joint_positions_a[rows], joint_positions_b=self.joint_positions_b[rows],
            lengths=self.lengths[rows],
        )

    def predict(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(N,) predicted distances between the two ends [m]."""
        a, b = self._ends(param, phi)
        return np.linalg.norm(a - b, axis=1)

    def position_errors(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(N, 3) the length error along the measured direction [m]."""
        a, b = self._ends(param, phi)
        direction = (a - b) / np.linalg.norm(a - b, axis=1, keepdims=True)
        return (self.lengths - np.linalg.norm(a - b, axis=1))[:, None] * direction

    def compute_error(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        a, b = self._ends(param, phi)
        return (self.lengths - np.linalg.norm(a - b, axis=1)) / self.sigma

    def linearize(self, param: Parametrisation, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        (ra, ja), (rb, jb) = (self._probe(param, q).linearize(param, phi) for q in self._configurations())
        shape = (self.n_rows, param.n_markers, 3)
        a, b = -ra.reshape(shape)[:, self.marker], -rb.reshape(shape)[:, self.marker]
        ja = ja.reshape(shape + (-1,))[:, self.marker]
        jb = jb.reshape(shape + (-1,))[:, self.marker]
        length = np.linalg.norm(a - b, axis=1)
        direction = (a - b) / length[:, None]
        jacobian = np.einsum("ni,nip->np", direction, ja - jb)
        return (self.lengths - length) / self.sigma, jacobian / self.sigma

    def _configurations(self):
        return self.joint_positions_a, self.joint_positions_b

    def _probe(self, param: Parametrisation, joint_positions: np.ndarray) -> PositionMeasurements:
        return unmeasured_points(joint_positions, param.n_markers)

    def _ends(self, param: Parametrisation, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a, b = (self._probe(param, q).predict(param, phi)[:, self.marker] for q in self._configurations())
        return a, b
