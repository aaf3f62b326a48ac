"""Base parameters: the combinations of the standard parameters that the torques determine.

Many standard parameters never show in the joint torques on their own (the
first body's mass on a base joint with a vertical axis), or only in fixed
combinations (a body's first moment with the mass of the bodies after it).
A column-pivoted QR of the regressor, its columns scaled by the parameters'
plausible sizes (:mod:`pincal.dynamics.scales`) and its rows by each
joint's noise, sorts the columns by what is new in each (``|R_kk|``,
non-increasing):

- *structurally dependent*: ``|R_kk|`` at round-off (below 1e-8 of the
  first): the column is a combination of the earlier ones; it is folded
  into them, and each base parameter is reported with what it combines
  (``upper_arm_link.mx + 0.612 forearm_link.m``, the coefficient in the units
  that make the sum homogeneous);
- *identified*: the data determines it to within its scale, i.e. the standard
  deviation it would have, given the noise and the earlier columns, ``1 /
  |R_kk|`` in scaled units, is at most ``std_fraction`` of its scale (the
  tolerance tied to the noise);
- *weak*: structurally independent but below that: left to the prior (or held
  at the URDF's value by plain least squares), and named.

Without a noise estimate (``std_fraction=None``) only the structural rank is decided.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import qr, solve_triangular

from pincal.records import dataclass

#: Columns whose new part is below this share of the first's are combinations of the earlier ones.
STRUCTURAL_TOLERANCE = 1e-8
#: A parameter is identified when its standard deviation from the data is at most this share of its scale.
STD_FRACTION = 1.0
#: Coefficients of a combination below this (in scaled units) are round-off and left out.
_COEFFICIENT_FLOOR = 1e-9


@dataclass(frozen=True)
class BaseParameters:
    """The base parameters of a regressor and what each one combines.

    Attributes:
        names: The standard parameters' names (all columns).
        base: Column index of each base parameter, in pivot order (identified ones first).
        identified: Per base parameter, whether the data determines it (else weak).
        dependent: Columns that are combinations of the base columns.
        combination: (r, p) ``K``: base parameter ``i`` is ``K[i] @ theta`` (``K[i, base[i]] = 1``).
        new_part: Per base parameter, ``|R_kk|``: the standard deviation it would have is its scale over this.
        condition_number: Of the identified base columns, each scaled to unit norm.
    """

    names: tuple[str, ...]
    base: np.ndarray
    identified: np.ndarray
    dependent: np.ndarray
    combination: np.ndarray
    new_part: np.ndarray
    condition_number: float

    @property
    def n_base(self) -> int:
        return len(self.base)

    @property
    def n_identified(self) -> int:
        return int(self.identified.sum())

    def values(self, theta: np.ndarray) -> np.ndarray:
        """(r,) the base parameters of standard parameters ``theta``."""
        return self.combination @ theta

    def text(self, i: int, digits: int = 4) -> str:
        """Base parameter ``i`` as a sum: ``upper_arm_link.mx + 0.612 forearm_link.m``."""
        terms = [self.names[self.base[i]]]
        for d in self.dependent:
            coefficient = self.combination[i, d]
            if coefficient == 0.0:
                continue
            sign = "-" if coefficient < 0 else "+"
            size = abs(coefficient)
            factor = "" if abs(size - 1.0) < 10 ** -digits else f"{size:.{digits}g} "
            terms.append(f"{sign} {factor}{self.names[d]}")
        return " ".join(terms)

    def merged_into(self, column: int) -> list[int]:
        """The base parameters a dependent column is folded into."""
        return [i for i in range(self.n_base) if self.combination[i, column] != 0.0]


def base_parameters(design: np.ndarray, scales: np.ndarray, names: tuple[str, ...],
                    std_fraction: float | None = STD_FRACTION) -> BaseParameters:
    """Decide the base parameters from a (weighted) design matrix.

    Args:
        design: (rows, p) the regressor, rows divided by their noise (or the triangular
            factor of it, :meth:`pincal.dynamics.equations.Equations.design`).
        scales: (p,) the parameters' plausible sizes.
        names: (p,) their names.
        std_fraction: The noise-tied tolerance (see the module's docstring); None for structure only.
    """
    scaled = design * scales
    _, factor, order = qr(scaled, mode="economic", pivoting=True, check_finite=False)
    diagonal = np.abs(np.diag(factor))
    p = scaled.shape[1]
    if diagonal.size == 0 or diagonal[0] == 0.0:
        return _nothing(names, p)
    structural = int(np.sum(diagonal > STRUCTURAL_TOLERANCE * diagonal[0]))
    identified = diagonal[:structural] >= (0.0 if std_fraction is None else 1.0 / std_fraction)
    base, dependent = order[:structural], np.sort(order[structural:])
    folded = solve_triangular(factor[:structural, :structural], factor[:structural, structural:])
    combination = np.zeros((structural, p))
    combination[np.arange(structural), base] = 1.0
    rest = order[structural:]
    for i in range(structural):
        for k, column in enumerate(rest):
            if abs(folded[i, k]) > _COEFFICIENT_FLOOR:
                combination[i, column] = folded[i, k] * scales[base[i]] / scales[column]
    kept = factor[:structural, :structural][:, identified]
    return BaseParameters(tuple(names), base, identified, dependent, combination, diagonal[:structural],
                          _condition(kept))


def _condition(columns: np.ndarray) -> float:
    if columns.shape[1] == 0:
        return float("nan")
    norms = np.linalg.norm(columns, axis=0)
    singular = np.linalg.svd(columns / norms, compute_uv=False)
    return float(singular[0] / singular[-1]) if singular[-1] > 0 else float("inf")


def _nothing(names: tuple[str, ...], p: int) -> BaseParameters:
    empty = np.zeros(0, dtype=int)
    return BaseParameters(tuple(names), empty, np.zeros(0, bool), np.arange(p), np.zeros((0, p)), np.zeros(0),
                          float("nan"))
