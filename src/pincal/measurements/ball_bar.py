r"""Ball-bar lengths from a fixed pivot: the tool point's distance to a named fixed point.

A ball bar (a telescoping bar between a ball in a socket on the table and
a ball on the tool) measures, in row ``i``, the distance ``L_i`` between
marker ``k``'s point and the fixed pivot ``P_j`` (unknown, in the
measurement frame, like the points of :mod:`pincal.measurements.fixed_point`).
The residual is :math:`(L_i - |T_{tool}(q_i; \phi)\, p_k - B^{-1} P_j|) / \sigma`:
the bar's length fixes the scale, and nothing here sees the measurement frame.
"""

from __future__ import annotations

from dataclasses import field, replace

import numpy as np

from pincal.records import dataclass
from pincal.measurements.fixed_point import point_offsets
from pincal.measurements.scalar import OneResidualPerRow
from pincal.model.parametrisation import Parametrisation


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
class BallBar(OneResidualPerRow):
    """Measured distances from the tool point to named pivots, at N configurations.

    Attributes:
        joint_positions: (N, n) joint readings in chain order [rad] / [m].
        points: (N,) name of the pivot (a fixed point) in each row.
        lengths: (N,) measured distances [m].
        sigma: Standard deviation of a length [m].
        marker: Index of the marker point carrying the tool ball (0 = marker 1).
        session: The session (pivot placement) the rows belong to.
    """

    joint_positions: np.ndarray
    points: tuple[str, ...]
    lengths: np.ndarray
    sigma: float = 1e-5
    marker: int = 0
    session: str = ""
    _last: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def n_rows(self) -> int:
        return len(self.points)

    @property
    def point_names(self) -> tuple[str, ...]:
        return tuple(sorted(set(self.points)))

    def subset(self, rows: np.ndarray) -> "BallBar":
        rows = np.arange(self.n_rows)[rows]
        return replace(self, joint_positions=self.joint_positions[rows], points=tuple(self.points[i] for i in rows),
                       lengths=self.lengths[rows])

    def predict(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(N,) predicted distances from the tool point to its pivot [m]."""
        return np.linalg.norm(point_offsets(self, param, phi)[0], axis=1)

    def position_errors(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(N, 3) the length error along the bar [m]."""
        offsets = point_offsets(self, param, phi)[0]
        length = np.linalg.norm(offsets, axis=1, keepdims=True)
        return (self.lengths[:, None] - length) * offsets / length

    def compute_error(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        return (self.lengths - self.predict(param, phi)) / self.sigma

    def linearize(self, param: Parametrisation, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        offsets, transposed = point_offsets(self, param, phi, weight=1.0 / self.sigma)
        length = np.linalg.norm(offsets, axis=1)
        direction = offsets / length[:, None]
        jacobian = np.einsum("pni,ni->pn", transposed, direction)  # (P, N)
        return (self.lengths - length) / self.sigma, jacobian.T
