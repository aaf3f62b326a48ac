r"""K-fold held-out errors of a calibration without refitting it K times: one Gauss-Newton step per fold.

A fold's fit is the fit of all rows less the fold's. Near the solution
``phi`` of all rows the problem is linear to within second order: with the
stacked weighted Jacobian ``J`` (prior included) and residual ``r`` at
``phi``, leaving out the fold's rows ``T`` moves the solution by

.. math:: \delta_T = (J^T J - J_T^T J_T)^{-1} (J^T r - J_T^T r_T),

the Gauss-Newton step of the other rows from ``phi`` (``J^T r`` is zero at
an exact minimum; it is kept, so that a solve that stopped early is not
favoured). The fold's rows are then judged by the full model at
``phi + delta_T``. This is the K-fold cross-validation of the linearised
problem, with the weights (noise level, robust reweighting), the free set
and the prior of the fit of all rows; it costs one small solve per fold
instead of K calibrations, which is what makes choosing between models on
every run affordable. ``benchmarks/model_selection.py`` holds it to real
K-fold cross-validation on the shared data sets.
"""

from __future__ import annotations

import numpy as np

from pincal.fit.gauge import step_basis
from pincal.fit.local_blocks import ArrowNormal
from pincal.fit.result import CalibrationResult
from pincal.fit.robust import RobustLoss, RobustProblem
from pincal.fit.validation import Validation, fold_parts, rms_of


def one_step_cross_validation(
    result: CalibrationResult, folds: int = 5, seed: int = 0, robust: RobustLoss | None = None
) -> Validation:
    """Held-out position errors of ``result`` in ``folds`` folds.

    The folds are those of :func:`pincal.fit.validation.cross_validate` with the
    same ``seed``; ``robust`` is the loss the result was fitted with, if any.
    ``errors_nominal`` holds the nominal model's errors on the same rows (its
    base and tool fitted to all rows: not held out).
    """
    param, nominal_phi = result.param, result.stages[0].solver.phi
    nominal, calibrated, held = [], [], []
    for judged, tests, moved in _folds(result, folds, seed, robust):
        nominal += [m.position_errors(param, nominal_phi) for m in judged]
        calibrated += [m.position_errors(param, moved) for m in judged]
        held.append(np.concatenate(tests))
    return Validation(folds, np.concatenate(nominal), np.concatenate(calibrated), np.concatenate(held))


def held_out_rms(result: CalibrationResult, folds: int = 5, seed: int = 0, robust: RobustLoss | None = None) -> float:
    """:func:`one_step_cross_validation`'s ``rms_calibrated`` [m], without the nominal model's errors (what a choice needs)."""
    return rms_of(np.concatenate([m.position_errors(result.param, moved)
                                  for judged, _, moved in _folds(result, folds, seed, robust) for m in judged]))


def _folds(result: CalibrationResult, folds: int, seed: int, robust: RobustLoss | None):
    """Per fold: each measurement model's held-out rows (as a model, and their indices) and the other rows' parameters."""
    target = RobustProblem(result.problem, robust, result.robust_threshold) if robust else result.problem
    models = result.problem.measurements
    rows_of = [_residual_rows(m) for m in models]
    steps = _reduced_steps if result.problem.local is not None else _dense_steps
    parts = list(fold_parts(models, folds, seed))
    for tests, step in zip(parts, steps(result, target, result.identifiability.free, rows_of, parts)):
        yield [model.subset(test) for model, test in zip(models, tests)], tests, target.retract(result.phi, step)


def _dense_steps(result: CalibrationResult, target, free: np.ndarray, rows_of, parts):
    """Each fold's step: the normal equations of all rows less the fold's, on the free columns."""
    blocks = target.linearize_blocks(result.phi)
    result.problem.forget_linearization()  # the result keeps its problem, not this linearisation
    jacobians = [j[:, free] for _, j in blocks]
    normal = sum(j.T @ j for j in jacobians)
    gradient = sum(j.T @ r for j, (r, _) in zip(jacobians, blocks))
    projector = _gauge_basis(result, free)
    for tests in parts:
        left_normal, left_gradient = normal.copy(), gradient.copy()
        for j, (r, _), rows, test in zip(jacobians, blocks, rows_of, tests):
            out = np.isin(rows, test)
            left_normal -= j[out].T @ j[out]
            left_gradient -= j[out].T @ r[out]
        step = np.zeros(result.param.size)
        step[free] = projector @ _solve(projector.T @ left_normal @ projector, projector.T @ left_gradient)
        yield step


def _reduced_steps(result: CalibrationResult, target, free: np.ndarray, rows_of, parts):
    """The same with the local blocks (many markers) eliminated: the arrowhead of all rows less the fold's."""
    family = result.problem.local
    splits = target.linearize_split(result.phi)
    normal = ArrowNormal.of(splits, family)
    result.problem.forget_linearization()  # the result keeps its problem, not this linearisation
    for tests in parts:
        fold = [s.rows(np.isin(rows, test)) for s, rows, test in zip(splits, rows_of, tests)]
        system = normal.minus(ArrowNormal.of(fold, family)).restricted(family, free)
        yield system.delta(family, *system.solve(0.0, rcond=1e-12))


def _residual_rows(model) -> np.ndarray:
    """The data row of each weighted residual of ``model``."""
    return np.repeat(model.group_rows(), model.group_size)


def _gauge_basis(result: CalibrationResult, free: np.ndarray) -> np.ndarray:
    """(F, F or F - 1) basis of the steps allowed: all, or those with no part along an unseen overall scale."""
    return step_basis(result.gauge_directions(), free)


def _solve(normal: np.ndarray, gradient: np.ndarray) -> np.ndarray:
    """``pinv(normal) gradient`` on unit-diagonal scaling (directions below 1e-12 of the largest dropped)."""
    diagonal = np.sqrt(np.clip(np.diag(normal), 1e-300, None))
    values, vectors = np.linalg.eigh(normal / np.outer(diagonal, diagonal))
    keep = values > 1e-12 * values[-1]
    z = vectors[:, keep] @ ((vectors[:, keep].T @ (gradient / diagonal)) / values[keep])
    return z / diagonal
