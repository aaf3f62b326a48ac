r"""A known distance between two fixed points (a fixture's sockets machined a certified distance apart).

Not a row of data but a fact about the fixture: the residual is
:math:`(D - |P_a - P_b|) / \sigma`. Fixed points alone cannot tell the
overall scale (scaling the arm, the tool point and the fixture together
moves no row); one known distance fixes it.
"""

from __future__ import annotations

import numpy as np

from pincal.records import dataclass
from pincal.errors import DataError
from pincal.model.parametrisation import Parametrisation

#: Default standard deviation of a known distance [m]: a certified gauge or a machined fixture.
KNOWN_DISTANCE_SIGMA = 1e-6


@dataclass(frozen=True)
class PointDistance:
    """The distance between fixed points ``a`` and ``b`` is ``length``.

    Attributes:
        a: Name of the first point.
        b: Name of the second point.
        length: The distance [m].
        sigma: Its standard deviation [m].
    """

    a: str
    b: str
    length: float
    sigma: float = KNOWN_DISTANCE_SIGMA

    def __post_init__(self) -> None:
        if self.a == self.b:
            raise DataError(f"a known distance needs two different points, not '{self.a}' twice")
        if not (np.isfinite(self.length) and self.length > 0):
            raise DataError(f"the distance between '{self.a}' and '{self.b}' must be a positive number of metres, "
                            f"not {self.length}")
        if not (np.isfinite(self.sigma) and self.sigma > 0):
            raise DataError(f"the uncertainty of the distance '{self.a}'-'{self.b}' must be positive, not {self.sigma}")

    n_residuals = 1

    def compute_error(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        return np.array([self.length - np.linalg.norm(self._difference(param, phi))]) / self.sigma

    def linearize(self, param: Parametrisation, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        columns = [param.point_slice.start + 3 * param.points.index(n) for n in (self.a, self.b)]
        return length_residual(self._difference(param, phi), columns, param.size, self.length, self.sigma)

    def _difference(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        for name in (self.a, self.b):
            if name not in param.points:
                raise DataError(f"the known distance names point '{name}', which no row visits")
        return param.point(phi, param.points.index(self.a)) - param.point(phi, param.points.index(self.b))


def length_residual(difference: np.ndarray, columns, size: int, length: float, sigma: float):
    """Weighted residual (known length minus ``|difference|``) and its (1, size) Jacobian.

    ``difference`` [m] is point a minus point b, whose three coordinates
    start at ``columns`` (a, b) of the parameter vector.
    """
    distance = np.linalg.norm(difference)
    jacobian = np.zeros((1, size))
    a, b = columns
    jacobian[0, a : a + 3] = difference / distance / sigma
    jacobian[0, b : b + 3] = -difference / distance / sigma
    return np.array([length - distance]) / sigma, jacobian
