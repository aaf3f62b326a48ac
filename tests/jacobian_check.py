"""Analytic Jacobians against central differences, with a tolerance that follows from the step.

A central difference ``D(h) = (f(x + h) - f(x - h)) / 2h`` is off from the
derivative by its truncation error, about ``(D(h) - D(2h)) / 3`` (it goes as
``h^2``: Richardson's estimate), and by round-off in ``f``, about
``eps (|f(x + h)| + |f(x - h)|) / 2h``, plus the rounding of ``x + h`` itself,
``eps |x| / h`` times the slope. Those are this step's errors on any processor
or BLAS kernel; a fixed relative tolerance judged against one machine's
luck is not. A wrong column is off by its own size, which is many orders
above the bound.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

EPS = np.finfo(float).eps
#: How far beyond the estimated error a column may be before it is called wrong.
SAFETY = 16.0
STEP = 1e-6


@dataclass(frozen=True)
class CentralDifferences:
    """``-d(residual)/d(phi)`` by central differences and the bound of its error, both (M, P)."""

    numeric: np.ndarray
    bound: np.ndarray


def central_differences(model, param, phi: np.ndarray, steps: np.ndarray | None = None) -> CentralDifferences:
    """Central differences of ``model.compute_error`` through ``param.retract`` (the Jacobian's sign convention).

    ``steps`` (P,) defaults to :data:`STEP` for every parameter; parameters on
    another scale (joint error weights) take their own.
    """
    steps = np.full(param.size, STEP) if steps is None else np.asarray(steps, float)
    numeric, bound = [], []
    for i, h in enumerate(steps):
        derivatives = []
        for scale in (1.0, 2.0):
            delta = np.zeros(param.size)
            delta[i] = scale * h
            plus = model.compute_error(param, param.retract(phi, delta))
            minus = model.compute_error(param, param.retract(phi, -delta))
            derivatives.append(-(plus - minus) / (2.0 * scale * h))
            if scale == 1.0:
                roundoff = EPS * (np.abs(plus) + np.abs(minus)) / (2.0 * h)
        first, second = derivatives
        truncation = np.abs(first - second) / 3.0
        argument = EPS * max(abs(phi[i]), 1.0) / h * np.abs(first).max()  # x + h is rounded too
        numeric.append(first)
        bound.append(SAFETY * (truncation + roundoff + argument))
    return CentralDifferences(np.column_stack(numeric), np.column_stack(bound))


def mismatched_columns(
    analytic: np.ndarray, check: CentralDifferences, names, model_rtol: float = 0.0
) -> dict[str, float]:
    """Columns whose analytic values miss the central differences by more than their error bound.

    ``model_rtol`` (relative to the column's largest entry) admits a stated
    approximation of the analytic Jacobian (the orientation rows take the
    derivative of log3 as the identity, exact only where the error is zero).
    Returns name -> the largest ratio of the miss to its allowance.
    """
    # Per column, not per entry: round-off comes from the predicted values (an angle of 1 rad less the
    # measured one), not from the small residual, and two steps' estimates can cancel by chance on one row.
    allowance = check.bound.max(axis=0) + model_rtol * np.abs(analytic).max(axis=0)
    allowance = np.maximum(allowance, np.finfo(float).tiny)
    ratio = np.abs(analytic - check.numeric).max(axis=0) / allowance
    return {str(n): float(r) for n, r in zip(names, ratio) if not r <= 1.0}


def jacobian_mismatch(model, param, phi: np.ndarray, steps=None, model_rtol: float = 0.0) -> dict[str, float]:
    """:func:`mismatched_columns` of ``model.linearize`` at ``phi`` (empty: every column right)."""
    _, analytic = model.linearize(param, phi)
    return mismatched_columns(analytic, central_differences(model, param, phi, steps), param.names, model_rtol)
