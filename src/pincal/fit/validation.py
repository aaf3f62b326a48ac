"""Held-out and k-fold cross-validation: the error on rows the fit did not see.

The training error of a calibration always looks good; what users can trust
is how well the calibrated model predicts measurements it was not fitted
to. Each fold is calibrated on the other rows (base and tool included) and
judged on its own rows; the nominal model is judged the same way (its best
base and tool fit on the training rows).
"""

from __future__ import annotations

import numpy as np

from pincal.records import dataclass
from pincal.errors import DataError


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
class Validation:
    """Position errors on held-out rows.

    Attributes:
        folds: Number of folds (1 for a single held-out split).
        errors_nominal: (R, 3) held-out errors of the nominal model [m] (its best base/tool on the training rows).
        errors_calibrated: (R, 3) held-out errors of the calibrated model [m].
        held_out_rows: Row indices that were held out, fold after fold (model after model within a fold).
        errors_alone: (R, 3) held-out errors of each fold's geometry alone (its geometric fit, what the
            URDF holds) where the folds' calibrations have joint errors, else None.
    """

    folds: int
    errors_nominal: np.ndarray
    errors_calibrated: np.ndarray
    held_out_rows: np.ndarray
    errors_alone: np.ndarray | None = None

    @property
    def rms_nominal(self) -> float:
        return rms_of(self.errors_nominal)

    @property
    def rms_calibrated(self) -> float:
        return rms_of(self.errors_calibrated)

    @property
    def rms_alone(self) -> float:
        """RMS of the geometry alone's held-out errors [m] (the calibrated model's where it is its own geometry)."""
        return rms_of(self.errors_calibrated if self.errors_alone is None else self.errors_alone)

    def as_dict(self) -> dict:
        out = {
            "folds": self.folds,
            "held_out_rows": int(self.held_out_rows.size),
            "rms_nominal": self.rms_nominal,
            "rms_calibrated": self.rms_calibrated,
            "max_nominal": float(np.max(np.linalg.norm(self.errors_nominal, axis=1))),
            "max_calibrated": float(np.max(np.linalg.norm(self.errors_calibrated, axis=1))),
        }
        if self.errors_alone is not None:
            out["rms_geometry_alone"] = self.rms_alone
            out["max_geometry_alone"] = float(np.max(np.linalg.norm(self.errors_alone, axis=1)))
        return out


def cross_validate(
    robot, measurements, folds: int = 5, seed: int = 0, progress=None, fit=None, **calibrate_options
) -> Validation:
    """K-fold cross-validation of :func:`pincal.calibrate` (or of ``fit``).

    Args:
        robot: The robot.
        measurements: One measurement model, or several (each split into the
            folds on its own, so every fold holds rows of every kind).
        folds: Number of folds (at least 2).
        seed: Seed of the random assignment of rows to folds.
        progress: Optional ``progress(done, total)`` called after each fold.
        fit: ``fit(robot, measurements, **calibrate_options) -> CalibrationResult``
            to validate instead of :func:`pincal.calibrate` (e.g. a fit that
            chooses its model, :func:`pincal.fit.model_selection.calibrate_auto`).
        **calibrate_options: Passed to :func:`pincal.calibrate` (prior, stages...).
    """
    models = _models(measurements)
    return _evaluate(robot, models, fold_parts(models, folds, seed), calibrate_options, progress, fit)


def fold_parts(models, folds: int, seed: int = 0) -> list[list[np.ndarray]]:
    """The held-out rows of each fold, per measurement model (seeded random assignment).

    Raises:
        DataError: Fewer than 2 folds, or more than a model has rows.
    """
    smallest = min(m.n_rows for m in models)
    if folds < 2 or folds > smallest:
        raise DataError(f"cross-validation needs 2 to {smallest} folds, not {folds}")
    rng = np.random.default_rng(seed)
    orders = [rng.permutation(m.n_rows) for m in models]
    return [[np.sort(order[i::folds]) for order in orders] for i in range(folds)]


def held_out(robot, measurements, rows, fit=None, **calibrate_options) -> Validation:
    """Calibrate (``fit``, default :func:`pincal.calibrate`) on all rows but ``rows`` and judge on ``rows``.

    ``rows``: the row indices of one measurement model, or a list of them, one per model of a list.
    """
    if isinstance(measurements, (list, tuple)):
        return _evaluate(robot, tuple(measurements), [[np.asarray(r) for r in rows]], calibrate_options, fit=fit)
    return _evaluate(robot, (measurements,), [[np.asarray(rows)]], calibrate_options, fit=fit)


def _models(measurements) -> tuple:
    return tuple(measurements) if isinstance(measurements, (list, tuple)) else (measurements,)


def _evaluate(robot, models, parts, calibrate_options, progress=None, fit=None) -> Validation:
    from pincal.fit.calibration import calibrate
    from pincal.fit.sessions import bind_one

    fit = fit or calibrate
    nominal, calibrated, alone, rows = [], [], [], []
    for tests in parts:
        train = [m.subset(np.setdiff1d(np.arange(m.n_rows), t)) for m, t in zip(models, tests)]
        result = fit(robot, train if len(train) > 1 else train[0], **calibrate_options)
        geometric = result.geometry_alone  # its own geometric fit: base and tool fitted on the same rows
        for model, test in zip(models, tests):
            judged = bind_one(result.param, model.subset(test))  # evaluated on its session's view
            nominal.append(judged.position_errors(result.param, result.stages[0].solver.phi))
            calibrated.append(judged.position_errors(result.param, result.phi))
            alone.append(bind_one(geometric.param, model.subset(test)).position_errors(geometric.param, geometric.phi))
        rows.append(np.concatenate(tests))
        if progress is not None:
            progress(len(rows), len(parts))
    errors_alone = np.concatenate(alone)
    errors_calibrated = np.concatenate(calibrated)
    return Validation(len(parts), np.concatenate(nominal), errors_calibrated, np.concatenate(rows),
                      None if np.array_equal(errors_alone, errors_calibrated, equal_nan=True) else errors_alone)


def rms_of(errors: np.ndarray) -> float:
    """RMS of (R, 3) position errors [m]: the root of the mean squared distance."""
    return float(np.sqrt(np.mean(np.sum(errors**2, axis=1))))
