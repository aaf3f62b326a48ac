r"""Directions to tool targets from a station: theodolite, total station without distance, a tracker's angles.

The station frame is the session's measurement frame, as survey instruments
define it: origin where the instrument's axes cross, ``z`` along the
standing axis (up, toward the zenith), ``x`` the zero direction of the
horizontal circle and ``y = z x x``. For target ``k`` at ``X = (x, y, z)``
in the station frame (row ``i``: :math:`X = B\,T_{tool}(q_i;\phi)\,p_k`, the
base ``B`` being the URDF root in the station frame, estimated):

.. math::

    Hz = \operatorname{atan2}(-y, x) \in [0, 2\pi), \qquad V = \operatorname{atan2}(\sqrt{x^2 + y^2}, z) \in [0, \pi]

``Hz`` is the horizontal angle, read clockwise seen from above (as a
theodolite's horizontal circle counts); ``V`` is the zenith angle (0 straight
up, :math:`\pi/2` level). Residuals are measured minus predicted angles
[rad] (``Hz`` wrapped to :math:`(-\pi, \pi]`) divided by the station's
angular noise ``sigma`` [rad]. Angles carry no length: without a scale bar
(:class:`~pincal.measurements.marker_distance.MarkerDistance`) or another
length the overall scale is not observable and is held (see
:mod:`pincal.fit.gauge`).
"""

from __future__ import annotations

from dataclasses import field, replace

import numpy as np

from pincal.records import dataclass
from pincal.io.units import ARCSEC
from pincal.measurements.position import PositionMeasurements
from pincal.model.parametrisation import Parametrisation


def angles_of(points: np.ndarray) -> np.ndarray:
    """(..., 2) horizontal angle in [0, 2 pi) and zenith angle [rad] of points (..., 3) in the station frame."""
    x, y, z = points[..., 0], points[..., 1], points[..., 2]
    horizontal = np.mod(np.arctan2(-y, x), 2.0 * np.pi)
    return np.stack([horizontal, np.arctan2(np.hypot(x, y), z)], axis=-1)


def directions_of(angles: np.ndarray) -> np.ndarray:
    """(..., 3) unit vectors in the station frame of (horizontal, zenith) angles (..., 2) [rad]."""
    horizontal, zenith = angles[..., 0], angles[..., 1]
    return np.stack([np.sin(zenith) * np.cos(horizontal), -np.sin(zenith) * np.sin(horizontal), np.cos(zenith)],
                    axis=-1)


def angle_derivatives(points: np.ndarray) -> np.ndarray:
    """(..., 2, 3) d(Hz, V)/dX at points (..., 3) in the station frame [rad/m]."""
    x, y, z = points[..., 0], points[..., 1], points[..., 2]
    rho2 = x * x + y * y
    rho = np.sqrt(rho2)
    r2 = rho2 + z * z
    out = np.zeros(points.shape[:-1] + (2, 3))
    out[..., 0, 0], out[..., 0, 1] = y / rho2, -x / rho2
    out[..., 1, 0], out[..., 1, 1], out[..., 1, 2] = z * x / (rho * r2), z * y / (rho * r2), -rho / r2
    return out


def wrapped(angle: np.ndarray) -> np.ndarray:
    """Angles [rad] wrapped to (-pi, pi]."""
    return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
class Bearings:
    """Horizontal and zenith angles of K tool targets from one station, at N configurations.

    Attributes:
        joint_positions: (N, n) joint readings in chain order [rad] / [m].
        angles: (N, K, 2) horizontal angle and zenith angle of each target
            [rad] in the station frame; NaN where the target was not sighted.
        sigma: Standard deviation of one angle [rad] (5 arc seconds: ``5 * ARCSEC``).
        session: The station (its placement is the session's base block).
    """

    joint_positions: np.ndarray
    angles: np.ndarray
    sigma: float = 5 * ARCSEC
    session: str = ""
    _probe: PositionMeasurements = field(init=False, repr=False, compare=False)

    tool_kind = "points"
    #: Residuals per sighting (one group for robust losses).
    group_size = 2
    n_frames = 0
    plane_names = ()
    point_names = ()

    def __post_init__(self) -> None:
        n, k = self.angles.shape[:2]
        object.__setattr__(self, "_probe", PositionMeasurements(self.joint_positions, np.zeros((n, k, 3)), 1.0))

    @property
    def n_rows(self) -> int:
        return self.angles.shape[0]

    @property
    def n_markers(self) -> int:
        return self.angles.shape[1]

    @property
    def seen(self) -> np.ndarray:
        """(N, K) True where the target was sighted."""
        return np.all(np.isfinite(self.angles), axis=2)

    @property
    def n_residuals(self) -> int:
        return 2 * int(self.seen.sum())

    def group_rows(self) -> np.ndarray:
        return np.nonzero(self.seen)[0]

    def subset(self, rows: np.ndarray) -> "Bearings":
        return replace(self, joint_positions=self.joint_positions[rows], angles=self.angles[rows])

    def directions(self) -> np.ndarray:
        """(N, K, 3) measured unit directions in the station frame (NaN where not sighted)."""
        return directions_of(self.angles)

    def targets(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(N, K, 3) predicted targets in the station frame [m]."""
        return self._probe.predict(param, phi)

    def predict(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(N, K, 2) predicted horizontal and zenith angles [rad]."""
        return angles_of(self.targets(param, phi))

    def angle_errors(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(R, 2) measured minus predicted (Hz, V) of every sighting [rad]."""
        return self._errors(self.predict(param, phi))

    def position_errors(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(R, 3) the measured direction at the predicted range minus the predicted target [m] (station frame)."""
        targets = self.targets(param, phi)[self.seen]
        ranges = np.linalg.norm(targets, axis=1, keepdims=True)
        return self.directions()[self.seen] * ranges - targets

    def compute_error(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        return self._errors(self.predict(param, phi)).reshape(-1) / self.sigma

    def linearize(self, param: Parametrisation, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Weighted residuals and the Jacobian: d(angles)/dX (chain rule) times the targets' Jacobian."""
        negative, jacobian = self._probe.linearize(param, phi)  # residual = 0 - predicted targets
        targets = -negative.reshape(self.n_rows, self.n_markers, 3)
        seen = self.seen
        chain = angle_derivatives(targets[seen])  # (R, 2, 3)
        rows = jacobian.reshape(self.n_rows, self.n_markers, 3, -1)[seen]  # (R, 3, P)
        angular = np.einsum("rij,rjp->rip", chain, rows).reshape(-1, param.size)
        return self._errors(angles_of(targets)).reshape(-1) / self.sigma, angular / self.sigma

    def _errors(self, predicted: np.ndarray) -> np.ndarray:
        seen = self.seen
        errors = self.angles[seen] - predicted[seen]
        errors[:, 0] = wrapped(errors[:, 0])
        return errors
