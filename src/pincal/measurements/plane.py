r"""Plane contacts (calibration table): a marker point touches a named, unknown plane.

Row ``i`` says that marker ``k``'s point touched plane ``j``: the predicted
distance of the point to the plane, :math:`n_j \cdot m_{ik} - c_j`, should
be zero. The residual is minus that distance [m] over ``sigma``. Contacts
carry no coordinates: together with the planes, the measurement frame
moves freely, and alone they cannot fix the overall scale.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from pincal.records import dataclass
from pincal.measurements.position import PositionMeasurements
from pincal.measurements.scalar import OneResidualPerRow, unmeasured_points
from pincal.model.parametrisation import Parametrisation


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
class PlaneContacts(OneResidualPerRow):
    """Contacts of a marker point with named planes at N configurations.

    Attributes:
        joint_positions: (N, n) joint readings in chain order [rad] / [m].
        planes: (N,) name of the plane touched in each row.
        sigma: Standard deviation of a contact's distance to its plane [m].
        marker: Index of the marker point that touches (0 = marker 1).
        session: The session (table placement) the rows belong to.
    """

    joint_positions: np.ndarray
    planes: tuple[str, ...]
    sigma: float = 1e-5
    marker: int = 0
    session: str = ""

    @property
    def n_rows(self) -> int:
        return len(self.planes)

    @property
    def plane_names(self) -> tuple[str, ...]:
        return tuple(sorted(set(self.planes)))

    def subset(self, rows: np.ndarray) -> "PlaneContacts":
        rows = np.arange(self.n_rows)[rows]
        return replace(self, joint_positions=self.joint_positions[rows], planes=tuple(self.planes[i] for i in rows))

    def distances(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(N,) signed distance of the touching point to its plane, as predicted [m]."""
        points = self._probe(param).predict(param, phi)[:, self.marker]
        normals, offsets = self._planes(param, phi)
        return np.einsum("ni,ni->n", normals, points) - offsets

    def predict(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(N,) predicted signed distance of the touching point to its plane [m] (measured: 0)."""
        return self.distances(param, phi)

    def position_errors(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(N, 3) the contact's error as a vector along the plane normal [m]."""
        normals, _ = self._planes(param, phi)
        return -self.distances(param, phi)[:, None] * normals

    def compute_error(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        return -self.distances(param, phi) / self.sigma

    def linearize(self, param: Parametrisation, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residuals and the Jacobian of the predicted distance."""
        probe = self._probe(param)
        negated, point_jacobian = probe.linearize(param, phi)  # probe measures zeros: residual = -prediction
        points = -negated.reshape(self.n_rows, param.n_markers, 3)[:, self.marker]
        point_jacobian = point_jacobian.reshape(self.n_rows, param.n_markers, 3, -1)[:, self.marker]
        normals, offsets = self._planes(param, phi)
        jacobian = np.einsum("ni,nip->np", normals, point_jacobian)
        index = self._plane_index(param)
        for k in range(len(param.planes)):
            rows = index == k
            da, db = param.plane_normal_derivatives(phi, k)
            start = param.plane_slice.start + 3 * k
            jacobian[rows, start] = points[rows] @ da
            jacobian[rows, start + 1] = points[rows] @ db
            jacobian[rows, start + 2] = -1.0
        distances = np.einsum("ni,ni->n", normals, points) - offsets
        return -distances / self.sigma, jacobian / self.sigma

    def _probe(self, param: Parametrisation) -> PositionMeasurements:
        return unmeasured_points(self.joint_positions, param.n_markers)

    def _plane_index(self, param: Parametrisation) -> np.ndarray:
        return np.array([param.planes.index(name) for name in self.planes])

    def _planes(self, param: Parametrisation, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        planes = [param.plane(phi, k) for k in range(len(param.planes))]
        index = self._plane_index(param)
        return np.array([planes[k][0] for k in index]), np.array([planes[k][1] for k in index])
