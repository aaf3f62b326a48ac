r"""Iterative linearised least squares: Gauss-Newton with the pseudo-inverse.

At each iteration the stacked residual ``r`` (measured - predicted) is
linearised at the current parameters, ``r ~ J dphi``; the step is
``dphi = pinv(J_s) r`` on the identifiable, column-scaled Jacobian ``J_s``;
the parameters are updated and the model re-linearised on the new values.
A step that does not lower the cost is retried with Levenberg-Marquardt
damping ``(J_s^T J_s + lambda I)``, so that bad starts still converge; the
damping is dropped again as soon as steps succeed, which leaves the plain
Gauss-Newton iteration near the solution.
"""

from __future__ import annotations

from functools import cached_property
from typing import Protocol

import numpy as np

from pincal.records import dataclass
from pincal.fit.local_blocks import ArrowNormal, LocalFamily, Restricted


class Gauge(Protocol):
    """A direction held fixed: its value at ``phi``, and the projection back onto it."""

    def direction(self, phi: np.ndarray) -> np.ndarray: ...

    def fix(self, phi: np.ndarray) -> np.ndarray: ...


class Problem(Protocol):
    """What the solver needs: residual, linearisation and the parameter update."""

    def compute_error(self, phi: np.ndarray) -> np.ndarray: ...

    def linearize_blocks(self, phi: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]: ...

    def retract(self, phi: np.ndarray, delta: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class SolverOptions:
    """Stopping rules and damping.

    A cost decrease is *negligible* when it is below ``cost_tolerance``
    times the variance of one residual at the current cost (``2 cost / dof``):
    it lowers chi-square by less than ``2 cost_tolerance`` (0.1 by default),
    which moves no estimate by a meaningful fraction of its standard
    deviation. Iterating on is then a crawl along a direction the data
    hardly see, not progress: the solve ends, converged, after two such
    iterations in a row, or at once when the linear model itself predicts
    no more than that.

    Attributes:
        max_iterations: Iteration cap.
        step_tolerance: Stop when the scaled step norm falls below this.
        cost_tolerance: Negligible cost decrease, in variances of one residual.
        damping: Start value of the Levenberg-Marquardt damping (0: pure Gauss-Newton first).
    """

    max_iterations: int = 50
    step_tolerance: float = 1e-10
    cost_tolerance: float = 0.05
    damping: float = 0.0


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
class SolverResult:
    """Outcome of one least-squares solve.

    Attributes:
        phi: Final parameters.
        cost: Final cost, half the squared norm of the weighted residual.
        costs: Cost at the start and after every accepted iteration.
        iterations: Number of linearisations.
        converged: True if a stopping rule (not the cap) ended the solve.
        message: Why the solver stopped.
    """

    phi: np.ndarray
    cost: float
    costs: tuple[float, ...]
    iterations: int
    converged: bool
    message: str


def solve(
    problem: Problem,
    phi0: np.ndarray,
    free: np.ndarray,
    options: SolverOptions = SolverOptions(),
    gauge: Gauge | None = None,
) -> SolverResult:
    """Minimise the problem's cost over the parameters marked ``free``.

    Args:
        gauge: Optional direction the data cannot see (the overall scale):
            steps keep no component along it, and each new point is brought
            back onto the gauge's manifold.
    """
    phi = phi0.copy()
    cost = _cost(problem.compute_error(phi))
    costs, damping, small_steps = [cost], _Damping(options.damping), 0
    for iteration in range(1, options.max_iterations + 1):
        system = _system(problem, phi, free, gauge)
        negligible = options.cost_tolerance * system.residual_variance(cost)
        if system.largest_decrease() <= negligible:
            return SolverResult(phi, cost, tuple(costs), iteration, True, "the linear model predicts no material decrease")
        step, new_phi, new_cost = _accepted_step(problem, phi, free, system, cost, damping, gauge)
        if step is None:
            return SolverResult(phi, cost, tuple(costs), iteration, True, "no step lowers the cost: at a minimum")
        decrease = cost - new_cost
        phi, cost = new_phi, new_cost
        costs.append(cost)
        if np.linalg.norm(step) < options.step_tolerance * (1.0 + np.sqrt(2.0 * cost)):
            return SolverResult(phi, cost, tuple(costs), iteration, True, "step below tolerance")
        small_steps = small_steps + 1 if decrease <= negligible else 0
        if small_steps == 2:
            return SolverResult(phi, cost, tuple(costs), iteration, True, "cost no longer decreases materially")
    return SolverResult(
        phi, cost, tuple(costs), options.max_iterations, False,
        f"did not converge in {options.max_iterations} iterations: the cost still falls materially",
    )


def stack_blocks(blocks: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Stacked residuals and Jacobians of residual blocks.

    The Jacobian is stacked through its transpose (one row per parameter),
    which is how the measurement models build theirs: the result is
    F-ordered, and ``jacobian.T`` is contiguous.
    """
    residual = np.concatenate([r for r, _ in blocks])
    return residual, np.concatenate([j.T for _, j in blocks], axis=1).T


class _Damping:
    """Levenberg-Marquardt damping with Nielsen's update; zero means a Gauss-Newton step."""

    def __init__(self, value: float) -> None:
        self.value, self.growth = value, 2.0

    def accept(self, gain: float) -> None:
        if self.value > 0.0:
            self.value *= max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3)
            self.growth = 2.0

    def reject(self, largest_singular_value: float) -> None:
        if self.value == 0.0:
            self.value = 1e-6 * largest_singular_value**2
        else:
            self.value *= self.growth
            self.growth = min(2.0 * self.growth, 1e6)


def _cost(residual: np.ndarray) -> float:
    return 0.5 * float(residual @ residual)


def _system(problem, phi: np.ndarray, free: np.ndarray, gauge: Gauge | None):
    """The linearised problem at ``phi``: reduced by its local blocks (many markers) when it has them, else dense."""
    family = getattr(problem, "local", None)
    if family is not None and gauge is None:
        return _ReducedSystem.of(problem.linearize_split(phi), family, free)
    return _ScaledSystem.of(problem.linearize_blocks(phi), free, None if gauge is None else gauge.direction(phi))


@dataclass(frozen=True, eq=False, repr=False)  # arrays: neither compared nor printed
class _ScaledSystem:
    """The linearised problem on the free, unit-norm columns, by its decomposition.

    ``J_s = J[:, free] diag(scale)`` (unit-norm columns, so that metres and
    radians weigh alike) has singular values ``s``, right vectors ``V^T``
    and ``U^T r = projected``.
    """

    s: np.ndarray
    vt: np.ndarray
    projected: np.ndarray
    scale: np.ndarray
    n_residuals: int
    free: np.ndarray

    @property
    def largest_singular_value(self) -> float:
        return float(self.s[0]) if self.s.size else 1.0

    def step(self, damping: float) -> np.ndarray:
        """The scaled step on the free parameters (Gauss-Newton at zero damping)."""
        return _damped_step(self.s, self.vt, self.projected, damping)

    def delta(self, step: np.ndarray, size: int) -> np.ndarray:
        """(size,) the step in parameter units."""
        delta = np.zeros(size)
        delta[self.free] = self.scale * step
        return delta

    def predicted_decrease(self, step: np.ndarray) -> float:
        """The cost decrease of ``step`` in the linear model."""
        return _cost(self.projected) - _cost(self.projected - self.s * (self.vt @ step))

    def largest_decrease(self) -> float:
        """The cost decrease of the full Gauss-Newton step in the linear model."""
        return _cost(self.projected[self.s > (self.s[0] * 1e-12 if self.s.size else 0.0)])

    def residual_variance(self, cost: float) -> float:
        """Variance of one weighted residual at ``cost`` (residuals less free parameters as degrees of freedom)."""
        return 2.0 * cost / max(self.n_residuals - self.s.size, 1)

    @classmethod
    def of(cls, blocks: list[tuple[np.ndarray, np.ndarray]], free: np.ndarray, blind: np.ndarray | None = None):
        """Decompose ``J[:, free]`` of the stacked blocks; with ``blind`` (a direction of phi), ``J_s (I - d d^T)``.

        From the small normal matrix, summed block by block, when it is well
        conditioned (its eigen-decomposition costs a fraction of an SVD of the
        tall Jacobian and loses nothing there), else from the stacked Jacobian
        itself. Rows of the transposed Jacobians are gathered, which is
        contiguous for the measurement models' F-ordered Jacobians.
        """
        rows = [jacobian.T[free] for _, jacobian in blocks]  # (F, M_b) each
        normal = sum(r @ r.T for r in rows)
        norms = np.sqrt(np.diag(normal))
        scale = 1.0 / np.where(norms > 0, norms, 1.0)
        n_residuals = sum(r.shape[1] for r in rows)
        if blind is None and n_residuals > 4 * len(norms):
            values, vectors = np.linalg.eigh(normal * np.outer(scale, scale))
            values, vectors = values[::-1], vectors[:, ::-1]
            if values[-1] > 1e-10 * values[0]:
                s = np.sqrt(values)
                gradient = sum(r @ residual for r, (residual, _) in zip(rows, blocks))
                return cls(s, vectors.T, (vectors.T @ (scale * gradient)) / s, scale, n_residuals, free)
        residual, jacobian = stack_blocks(blocks)
        scaled = jacobian[:, free] * scale
        if blind is not None:
            d = blind[free] / scale
            d = d / np.linalg.norm(d)
            scaled = scaled - np.outer(scaled @ d, d)
        u, s, vt = np.linalg.svd(scaled, full_matrices=False)
        return cls(s, vt, u.T @ residual, scale, residual.size, free)


def _accepted_step(problem, phi, free, system, cost, damping: _Damping, gauge=None):
    """A cost-lowering step: Gauss-Newton while it works, damped when it does not."""
    for _ in range(60):
        step = system.step(damping.value)
        new_phi = problem.retract(phi, system.delta(step, phi.size))
        if gauge is not None:
            new_phi = gauge.fix(new_phi)
        new_cost = _cost(problem.compute_error(new_phi))
        predicted = system.predicted_decrease(step)
        if np.isfinite(new_cost) and new_cost <= cost:
            damping.accept((cost - new_cost) / predicted if predicted > 0 else 1.0)
            return step, new_phi, new_cost
        damping.reject(system.largest_singular_value)
    return None, phi, cost


@dataclass(frozen=True, eq=False, repr=False)
class _ReducedSystem:
    """The linearised problem with its local blocks eliminated (:mod:`pincal.fit.local_blocks`).

    The same steps as :class:`_ScaledSystem` on the same unit-norm columns:
    ``(H_s + lambda I) x = g_s`` solved by the Schur complement of the local
    blocks instead of a decomposition of the whole matrix. A singular
    reduced matrix is pseudo-inverted (the dense path's fall-back is the
    decomposition of the stacked Jacobian; the identifiable set is full rank).
    """

    system: Restricted
    family: LocalFamily
    n_residuals: int

    @classmethod
    def of(cls, splits, family: LocalFamily, free: np.ndarray) -> "_ReducedSystem":
        normal = ArrowNormal.of(splits, family)
        return cls(normal.restricted(family, free), family, sum(s.n_residuals for s in splits))

    @cached_property
    def _gauss_newton(self) -> np.ndarray:
        x_global, x_local = self.system.solve(0.0)
        return np.concatenate([x_global, x_local.reshape(-1)])

    @cached_property
    def largest_singular_value(self) -> float:
        return float(np.sqrt(max(self.system.largest_eigenvalue(), 0.0))) or 1.0

    def _gradient(self) -> np.ndarray:
        return np.concatenate([self.system.g_global, self.system.g_local.reshape(-1)])

    def largest_decrease(self) -> float:
        return 0.5 * float(self._gradient() @ self._gauss_newton)

    def residual_variance(self, cost: float) -> float:
        return 2.0 * cost / max(self.n_residuals - self.system.n_free, 1)

    def step(self, damping: float) -> np.ndarray:
        if damping == 0.0:
            return self._gauss_newton
        x_global, x_local = self.system.solve(damping)
        return np.concatenate([x_global, x_local.reshape(-1)])

    def delta(self, step: np.ndarray, size: int) -> np.ndarray:
        n = self.system.index.size
        return self.system.delta(self.family, step[:n], step[n:].reshape(-1, 3))

    def predicted_decrease(self, step: np.ndarray) -> float:
        n = self.system.index.size
        x_global, x_local = step[:n], step[n:].reshape(-1, 3)
        return float(self._gradient() @ step) - 0.5 * self.system.quadratic(x_global, x_local)


def _damped_step(s: np.ndarray, vt: np.ndarray, projected: np.ndarray, damping: float) -> np.ndarray:
    """``pinv(J) r`` (damping 0) or the Levenberg-Marquardt step, from the SVD of ``J``."""
    if damping == 0.0:
        keep = s > s[0] * 1e-12 if s.size else s.astype(bool)
        return vt[keep].T @ (projected[keep] / s[keep])
    return vt.T @ (s * projected / (s**2 + damping))

