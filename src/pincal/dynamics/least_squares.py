"""Weighted least squares on the base parameters, each joint weighted by its own noise.

1. Least squares on the structural base parameters (every combination the
   torques determine, :mod:`pincal.dynamics.base_parameters`) gives residuals;
   joint ``j``'s noise ``sigma_j`` is their RMS (the degrees of freedom shared
   out by rows). The rows are weighted by ``1 / sigma_j`` and the fit and the
   noise re-estimated; three rounds settle it.
2. With the final weights, the base parameters are decided again with the
   tolerance tied to that noise: those the data determines to within their
   scale are *identified*, the others *weak* (still estimated here, as plain
   least squares does, with their large standard deviations; the physically
   consistent fit leaves them to the prior).
3. The covariance of the base parameters is ``(A^T A)^-1`` of the weighted
   design ``A`` (unit noise), inflated by the residuals' correlation in time
   (filtered residuals of neighbouring fit rows are not independent;
   :func:`correlation_factor`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lstsq, solve_triangular

from pincal.dynamics.base_parameters import STD_FRACTION, BaseParameters, base_parameters
from pincal.dynamics.equations import Equations

ROUNDS = 3


@dataclass(frozen=True)
class LeastSquaresFit:
    """Weighted least squares on the base parameters.

    Attributes:
        base: The base parameters (decided with the final noise).
        values: (r,) base parameter values.
        std: (r,) their standard deviations.
        covariance: (r, r).
        theta: (p,) standard parameters reproducing ``values``: the nearest to the URDF's in the
            scaled metric (what the data does not see stays at the URDF's).
        noise: (n,) each joint's noise [N m, N] (NaN for a joint without rows).
        correlation_factor: The variance inflation applied for correlated residuals (>= 1).
    """

    base: BaseParameters
    values: np.ndarray
    std: np.ndarray
    covariance: np.ndarray
    theta: np.ndarray
    noise: np.ndarray
    correlation_factor: float = 1.0

    def with_correlation(self, factor: float) -> "LeastSquaresFit":
        """The same fit with its covariance inflated by ``factor`` (see :func:`correlation_factor`)."""
        factor = max(1.0, float(factor))
        scale = factor / self.correlation_factor
        return LeastSquaresFit(self.base, self.values, self.std * np.sqrt(scale), self.covariance * scale, self.theta,
                               self.noise, factor)


def weighted_least_squares(equations: Equations, scales: np.ndarray, nominal: np.ndarray, names: tuple[str, ...],
                           noise: np.ndarray | None = None, std_fraction: float | None = STD_FRACTION) -> LeastSquaresFit:
    """Fit the base parameters to ``equations`` (see the module's docstring).

    Args:
        equations: The fit rows' torque equations.
        scales: (p,) the parameters' scales.
        nominal: (p,) the URDF's parameters (what weak parameters are held at).
        names: (p,) the parameters' names.
        noise: (n,) each joint's noise, if known (else estimated from the residuals).
        std_fraction: The noise-tied identifiability tolerance.
    """
    used = equations.counts > 0
    weights = np.where(used, 1.0, 0.0) if noise is None else np.where(used, 1.0 / noise, 0.0)
    rounds = ROUNDS if noise is None else 1
    for _ in range(rounds):
        structural = base_parameters(equations.design(weights), scales, names, None)
        theta = _solve(equations, weights, structural, nominal, scales)
        if rounds > 1:
            noise = _noise(equations, theta, structural.n_base)
            weights = np.where(used, 1.0 / noise, 0.0)
    base = base_parameters(equations.design(weights), scales, names, std_fraction)
    theta = _solve(equations, weights, base, nominal, scales)
    covariance = _covariance(equations, weights, base, scales)
    std = np.sqrt(np.diag(covariance))
    return LeastSquaresFit(base, base.values(theta), std, covariance, theta, noise)


def correlation_factor(residuals: np.ndarray, max_lag: int = 50) -> float:
    """Variance inflation for residuals correlated in time: ``1 + 2 sum_k rho_k`` over the lags until the
    autocorrelation first drops to zero (Geyer's initial positive sequence), at least 1.

    Args:
        residuals: (M, n) fit-row residuals in time order, NaN columns ignored.
    """
    factors = []
    for column in residuals.T:
        if np.isnan(column).any() or np.std(column) == 0:
            continue
        r = column - column.mean()
        variance = float(r @ r)
        total = 1.0
        for lag in range(1, min(max_lag, len(r) // 4) + 1):
            rho = float(r[:-lag] @ r[lag:]) / variance
            if rho <= 0:
                break
            total += 2 * rho
        factors.append(total)
    return max(1.0, float(np.median(factors))) if factors else 1.0


def _solve(equations: Equations, weights: np.ndarray, base: BaseParameters, nominal: np.ndarray,
           scales: np.ndarray) -> np.ndarray:
    """Standard parameters whose base parameters fit the equations, nearest to the URDF's in the scaled metric.

    The data sees theta only through the base parameters (``Y theta = Y_B K theta``): solve for them,
    then complete theta by the least (scaled) change from the URDF's values.
    """
    system, target = equations.system(weights)
    combination = base.combination
    phi = lstsq(system[:, base.base], target, check_finite=False)[0]
    change = lstsq(combination * scales, phi - combination @ nominal, check_finite=False)[0]
    return nominal + scales * change


def _noise(equations: Equations, theta: np.ndarray, n_parameters: int) -> np.ndarray:
    """Each joint's residual RMS, the degrees of freedom shared out by rows."""
    counts = equations.counts.astype(float)
    share = n_parameters * counts / max(counts.sum(), 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        noise = np.sqrt(equations.residual_squares(theta) / np.maximum(counts - share, 1.0))
    noise[counts == 0] = np.nan
    floor = np.nanmax(noise) * 1e-9 if np.isfinite(noise).any() else 1.0
    return np.where(np.isnan(noise), noise, np.maximum(noise, floor))


def _covariance(equations: Equations, weights: np.ndarray, base: BaseParameters, scales: np.ndarray) -> np.ndarray:
    """(r, r) covariance of the base parameters at unit weighted noise."""
    from scipy.linalg import qr

    system, _ = equations.system(weights)
    r = base.n_base
    if not r:
        return np.zeros((0, 0))
    s = scales[base.base]
    factor = qr(system[:, base.base] * s, mode="r", check_finite=False)[0][:r]
    inverse = solve_triangular(factor, np.eye(r))
    return (inverse @ inverse.T) * np.outer(s, s)
