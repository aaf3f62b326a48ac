"""A calibration's parameter covariance and noise, with the directions no data sees taken out exactly.

The noise is the weighted measurement residual's scatter, its degrees of
freedom the residuals less the free parameters (a gauge direction is not
estimated); the covariance is the inverse of the normal matrix on the free
parameters, scaled by the noise, in the subspace the solver steps in.
"""

from __future__ import annotations

import numpy as np

from pincal.fit.gauge import step_basis
from pincal.fit.identifiability import right_singular
from pincal.fit.local_blocks import covariance as local_covariance
from pincal.model.parametrisation import Parametrisation
from pincal.model.scale import scale_direction


def gauge_directions(param: Parametrisation, phi: np.ndarray, scale_observable: bool) -> tuple[np.ndarray, ...]:
    return () if scale_observable else (scale_direction(param, phi),)


def residual_noise(residual: np.ndarray, free: np.ndarray, gauge: tuple[np.ndarray, ...] = ()) -> float:
    """Standard deviation of one weighted measurement residual (residuals less free parameters as degrees of freedom)."""
    dof = residual.size - int(free.sum()) + len(gauge)
    return float(np.sqrt(residual @ residual / dof)) if dof > 0 else float("nan")


def scaled_covariance(jacobian, free: np.ndarray, gauge: tuple[np.ndarray, ...], factor: float) -> np.ndarray:
    """``factor`` times the inverse of the normal matrix on the free parameters (prior rows included).

    ``jacobian`` is the stacked weighted one, or ``(ArrowNormal, LocalFamily)``
    of the split ones (many markers: :mod:`pincal.fit.local_blocks`; no gauge
    on that path). Gauge directions are taken out exactly (the covariance of
    the estimate whose steps have no part along them, as the solver's):
    inverted, their singular values are round-off and would differ from one
    machine to the next.
    """
    if isinstance(jacobian, tuple):
        normal, family = jacobian
        return factor * local_covariance(normal, family, free)
    size = jacobian.shape[1]
    covariance = np.zeros((size, size))
    basis = step_basis(gauge, free)
    j = jacobian[:, free] @ basis
    norms = np.linalg.norm(j, axis=0)
    s, vt = right_singular(j / norms)
    inverse = basis @ ((vt.T / s**2) @ vt / np.outer(norms, norms)) @ basis.T
    covariance[np.ix_(free, free)] = factor * inverse
    return covariance
