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
3. The covariance of the base parameters is ``B = (A^T A)^-1`` of the
   weighted design ``A`` (unit noise) where the residuals are white; the
   fit rows' filtered residuals are not (neighbours share the filter's
   response, and what the model misses is slow), so
   :func:`robust_covariance` replaces it by the sandwich ``B S B``, with
   ``S`` the covariance of ``A^T e`` for residuals ``e`` that are, per joint,
   a stationary process independent of the motion: its autocovariance
   ``c_j(tau)``, estimated from the residuals themselves (a few scalars per
   joint, Bartlett weights), gives
   ``S = sum_j sum_tau w_tau c_j(tau) sum_t (a_jt a_j,t+tau^T + a_j,t+tau a_jt^T)``.
   The Newey-West estimate of ``S`` from the scores' own cross-products
   (an r x r matrix from as many rows as a few cut-off periods hold) has the
   same diagonal on average, but its small eigenvalues are far too small:
   on simulated truths the error's Mahalanobis length per parameter was 15
   to 20 with it, 1.2 to 1.6 with this one (``benchmarks/dynamics_simulated.py``).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lstsq, solve_triangular

from pincal.records import dataclass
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
        correlation_factor: The median ratio of the robust variances to the white-noise ones (1 until
            :func:`robust_covariance` is applied).
    """

    base: BaseParameters
    values: np.ndarray
    std: np.ndarray
    covariance: np.ndarray
    theta: np.ndarray
    noise: np.ndarray
    correlation_factor: float = 1.0

    def with_covariance(self, covariance: np.ndarray) -> "LeastSquaresFit":
        """The same fit with another covariance of its base parameters."""
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = float(np.nanmedian(np.diag(covariance) / np.diag(self.covariance))) if len(covariance) else 1.0
        return LeastSquaresFit(self.base, self.values, np.sqrt(np.maximum(np.diag(covariance), 0.0)), covariance,
                               self.theta, self.noise, ratio)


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


def robust_covariance(fit: LeastSquaresFit, rows: list[tuple[np.ndarray, np.ndarray]],
                      lags: int | None = None) -> np.ndarray:
    """The sandwich covariance ``B S B`` of the base parameters (see the module's docstring).

    Args:
        fit: Its ``covariance`` is the bread ``B`` (white, unit weighted noise).
        rows: Per recording, its fit rows in time order: (M, n, r) the weighted base columns ``a_jt`` and
            (M, n) the weighted residuals ``e_jt``.
        lags: Bartlett window in fit rows (default ``4 (M / 100)^(2/9)``, at least 8: two cut-off periods).
    """
    r = fit.base.n_base
    middle = np.zeros((r, r))
    for design, residuals in rows:
        count = len(residuals)
        window = lags if lags is not None else max(8, int(np.ceil(4 * (count / 100) ** (2 / 9))))
        for j in range(residuals.shape[1]):
            a, e = design[:, j, :], residuals[:, j]
            if not np.any(e):
                continue
            shifted = e @ e / count * a  # sum over lags of w c(tau) a_{t+tau}, built as one (M, r) array
            for lag in range(1, min(window, count - 1) + 1):
                weight = (1.0 - lag / (window + 1)) * float(e[lag:] @ e[:-lag]) / count
                shifted[:-lag] += weight * a[lag:]
                shifted[lag:] += weight * a[:-lag]
            middle += a.T @ shifted
    middle = 0.5 * (middle + middle.T)
    bread = fit.covariance
    return bread @ middle @ bread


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
