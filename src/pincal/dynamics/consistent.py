"""The physically consistent fit: standard parameters that every link can really have.

Solved as one convex problem (cvxpy, with the Clarabel interior-point solver):

    minimise   sum_j |Y_j theta - tau_j|^2 / sigma_j^2  +  w sum_k ((theta_k - theta_URDF,k) / s_k)^2
    subject to T_b (J(theta_b) - J_kept,b) T_b  >=  eps_b 1      (each body b: an LMI, 4 x 4)
               J(payload) >= eps 1                                 (an identified payload)
               viscous, Coulomb friction and rotor inertia >= 0

``J`` is the pseudo-inertia (:mod:`pincal.dynamics.bodies`), linear in a
body's standard parameters, and ``J_kept`` that of the body's links other
than its carrier (they keep their URDF inertials): the constraint makes the
carrier link itself physically consistent, so that the URDF written from
the result is (triangle inequalities included). ``T_b = diag(1/L_b, 1/L_b,
1/L_b, 1)`` puts the matrix in kilograms and ``eps_b = 1e-6 m_b``. The sum
over ``k`` runs over the bodies' standard parameters: the URDF's inertials
are the prior, ``w`` its weight (chosen by held-out error, see
:func:`choose_weight`), ``s_k`` the parameters' scales. Drive terms have no
prior. A solver that does not report an optimal solution raises
:class:`SolverFailure`: it is reported, never replaced by another answer.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from pincal.records import dataclass
from pincal.dynamics.bodies import consistency_margin, pseudo_inertia, pseudo_inertia_map, standard_parameters
from pincal.dynamics.equations import Equations
from pincal.dynamics.regressor import TorqueRegressor
from pincal.errors import PincalError

#: Prior weights tried, strongest first (w = 1: the prior's standard deviation is one scale).
WEIGHTS = (1e4, 1e3, 1e2, 1e1, 1.0, 1e-1, 1e-2, 1e-3)
#: A weaker prior is chosen only if it predicts the selection block this much better.
BETTER = 0.02
_MARGIN = 1e-6


class SolverFailure(PincalError):
    """The convex solver did not find the physically consistent fit (its status says why)."""


@dataclass(frozen=True)
class ConsistentFit:
    """The physically consistent fit.

    Attributes:
        theta: (p,) standard parameters (bodies, drives, payload, gains).
        weight: The prior's weight.
        status: The solver's status (``optimal``).
        solver: The solver's name.
        seconds: Solve time [s].
        margins: Per body, the smallest eigenvalue of the carrier link's scaled pseudo-inertia [kg].
    """

    theta: np.ndarray
    weight: float
    status: str
    solver: str
    seconds: float
    margins: np.ndarray


@dataclass(frozen=True)
class WeightChoice:
    """The prior weights tried, each one's score on the selection block, and the one chosen."""

    weights: tuple[float, ...]
    scores: tuple[float | None, ...]  # chi-square per row on the selection block (None: the solve failed)
    failures: tuple[str, ...]
    chosen: float


class ConsistentProblem:
    """The convex problem for one regressor, compiled once, solved for several data sets and weights."""

    def __init__(self, regressor: TorqueRegressor, scales: np.ndarray, lengths: np.ndarray) -> None:
        import cvxpy as cp

        self.regressor, self.scales = regressor, scales
        p = regressor.n_parameters
        self.nominal = regressor.nominal()
        self._system = cp.Parameter((p, p))
        self._target = cp.Parameter(p)
        self._weight = cp.Parameter(nonneg=True)
        self._x = cp.Variable(p)
        inertial = regressor.indices("inertial")
        prior = cp.sum_squares(self._x[inertial] - self.nominal[inertial] / scales[inertial])
        objective = cp.sum_squares(self._system @ self._x - self._target) + self._weight * prior
        constraints = []
        mapping = pseudo_inertia_map()
        self._bodies = []
        for b, body in enumerate(regressor.bodies):
            columns = np.arange(10 * b, 10 * b + 10)
            kept = pseudo_inertia(standard_parameters(body.kept_inertia()))
            t = np.diag([1 / lengths[b]] * 3 + [1.0])
            margin = _MARGIN * max(body.nominal.mass, 0.1)
            constraints.append(self._lmi(cp, mapping, columns, kept, t, margin))
            self._bodies.append((columns, kept, t))
        payload = regressor.indices("payload")
        if len(payload):
            t = np.diag([10.0] * 3 + [1.0])
            constraints.append(self._lmi(cp, mapping, payload, np.zeros((4, 4)), t, _MARGIN))
        nonnegative = np.concatenate([regressor.indices(k) for k in ("viscous", "coulomb", "rotor_inertia")])
        if len(nonnegative):
            constraints.append(self._x[nonnegative] >= 0)
        self._problem = cp.Problem(cp.Minimize(objective), constraints)

    def _lmi(self, cp, mapping, columns, kept, t, margin):
        vector = mapping @ cp.multiply(self.scales[columns], self._x[columns])
        matrix = cp.reshape(vector, (4, 4), order="C")
        scaled = t @ ((matrix + matrix.T) / 2 - kept) @ t
        return scaled >> margin * np.eye(4)

    def solve(self, equations: Equations, noise: np.ndarray, weight: float) -> ConsistentFit:
        """The consistent fit of ``equations`` (rows weighted by ``1 / noise``) with prior weight ``weight``.

        Raises:
            SolverFailure: The solver's status is not optimal, or it fails.
        """
        import cvxpy as cp

        weights = np.where(equations.counts > 0, 1.0 / np.where(np.isnan(noise), 1.0, noise), 0.0)
        system, target = equations.system(weights)
        p = self.regressor.n_parameters
        full = np.zeros((p, p))
        full[: len(system)] = system
        padded = np.zeros(p)
        padded[: len(target)] = target
        self._system.value = full * self.scales
        self._target.value = padded
        self._weight.value = weight
        started = time.perf_counter()
        try:
            with warnings.catch_warnings():  # cvxpy warns of an inaccurate solution: its status says so, below
                warnings.simplefilter("ignore", UserWarning)
                self._problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError as exc:
            raise SolverFailure(f"the physically consistent fit failed (Clarabel: {exc}); nothing written") from None
        status = str(self._problem.status)
        if status != cp.OPTIMAL or self._x.value is None:
            raise SolverFailure(f"the physically consistent fit did not converge (Clarabel status: {status}, prior "
                                f"weight {weight:g}); nothing written")
        theta = self.scales * np.asarray(self._x.value)
        margins = np.array([np.linalg.eigvalsh(t @ (pseudo_inertia(theta[columns]) - kept) @ t)[0]
                            for columns, kept, t in self._bodies])
        return ConsistentFit(theta, weight, status, "CLARABEL", time.perf_counter() - started, margins)


def choose_weight(problem: ConsistentProblem, fit: Equations, selection: Equations, noise: np.ndarray,
                  weights: tuple[float, ...] = WEIGHTS) -> WeightChoice:
    """The prior weight: fitted on ``fit``, judged on ``selection`` (a later block of the training data).

    The score is the selection block's chi-square per row (each joint's residuals over its noise).
    Strongest first; a weaker prior is taken only where it scores ``BETTER`` (2%) below the best
    stronger one. A weight whose solve fails is reported and skipped; if all fail, SolverFailure.
    """
    scores, failures = [], []
    chosen, best = None, np.inf
    rows = max(int(selection.counts.sum()), 1)
    variance = np.where(np.isnan(noise), 1.0, noise) ** 2
    for weight in weights:
        try:
            candidate = problem.solve(fit, noise, weight)
        except SolverFailure as exc:
            scores.append(None)
            failures.append(str(exc))
            continue
        score = float(np.sum(selection.residual_squares(candidate.theta) / variance) / rows)
        scores.append(score)
        if score < best * (1.0 - BETTER):
            chosen, best = weight, score
    if chosen is None:
        raise SolverFailure(failures[-1] if failures else "the physically consistent fit failed")
    return WeightChoice(tuple(weights), tuple(scores), tuple(failures), chosen)


def is_consistent(regressor: TorqueRegressor, theta: np.ndarray, tolerance: float = 0.0) -> np.ndarray:
    """(bodies,) whether each body's standard parameters in ``theta`` are physically consistent (``J >= 0``)."""
    out = []
    for b, body in enumerate(regressor.bodies):
        params = theta[10 * b: 10 * b + 10]
        scale = max(body.nominal.mass, 0.1)
        out.append(consistency_margin(params) >= -tolerance * scale)
    return np.array(out)
