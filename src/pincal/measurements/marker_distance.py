r"""A known distance between two tool targets (a scale bar carried by the tool).

Not a row of data but a fact about the tool: the residual is
:math:`(D - |p_a - p_b|) / \sigma` with ``p_a``, ``p_b`` the two markers'
points in the tool frame. Directions alone (theodolites, cameras watching
unknown targets) cannot tell the overall scale; a bar of certified length
whose two ends are sighted like any other target fixes it.
"""

from __future__ import annotations

import numpy as np

from pincal.records import dataclass
from pincal.errors import DataError
from pincal.measurements.point_distance import KNOWN_DISTANCE_SIGMA, length_residual
from pincal.model.parametrisation import Parametrisation


@dataclass(frozen=True)
class MarkerDistance:
    """Markers ``a`` and ``b`` (0-based: 0 is marker 1) are ``length`` apart on the tool.

    Attributes:
        a: Index of the first marker.
        b: Index of the second marker.
        length: The distance [m].
        sigma: Its standard deviation [m].
    """

    a: int
    b: int
    length: float
    sigma: float = KNOWN_DISTANCE_SIGMA

    def __post_init__(self) -> None:
        if self.a == self.b or min(self.a, self.b) < 0:
            raise DataError(f"a scale bar needs two different markers, not markers {self.a + 1} and {self.b + 1}")
        if not (np.isfinite(self.length) and self.length > 0):
            raise DataError(f"the scale bar's length must be a positive number of metres, not {self.length}")
        if not (np.isfinite(self.sigma) and self.sigma > 0):
            raise DataError(f"the scale bar's uncertainty must be positive, not {self.sigma}")

    n_residuals = 1

    def compute_error(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        return np.array([self.length - np.linalg.norm(self._difference(param, phi))]) / self.sigma

    def linearize(self, param: Parametrisation, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        columns = [param.tool_slice.start + 3 * k for k in (self.a, self.b)]
        return length_residual(self._difference(param, phi), columns, param.size, self.length, self.sigma)

    def _difference(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        if max(self.a, self.b) >= param.n_markers:
            raise DataError(f"the scale bar names marker {max(self.a, self.b) + 1}, but the rows sight "
                            f"{param.n_markers} marker(s)")
        points = param.tool_points(phi)
        return points[self.a] - points[self.b]
