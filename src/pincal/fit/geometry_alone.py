"""The geometry a user loads alone, judged as it is used: read back from its file, base and tool refitted.

A controller, MoveIt or robot_state_publisher load the calibrated URDF
alone; a DH table or UR's kinematics file is used alone too. What they hold
is :attr:`~pincal.fit.result.CalibrationResult.geometry_alone` (the geometric
fit of the same rows), not the whole model's geometry, whose joint errors
they would drop. This module checks that claim the way a user would: the
exported geometry is loaded back (the URDF by Pinocchio), the instrument's
placement and the markers are fitted to the training rows on it
(:func:`~pincal.fit.calibration.fit_base_and_tool`), and the held-out rows
are predicted.
"""

from __future__ import annotations

import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from pincal.fit.calibration import calibrate, fit_base_and_tool
from pincal.fit.result import CalibrationResult
from pincal.fit.sessions import bind_one
from pincal.fit.validation import Validation, fold_parts
from pincal.model.robot import Robot, load_robot

#: Options of a calibration that also apply to fitting base and tool on a loaded geometry.
_PLACEMENT_OPTIONS = ("robust", "remounted", "known_distances")


def urdf_alone(result: CalibrationResult) -> Robot:
    """The URDF that ``pincal calibrate --out`` writes for ``result``, loaded back by Pinocchio (encoder offsets folded)."""
    robot = result.param.robot
    data = robot.urdf.patched(result.geometry_alone.joint_origins(fold_offsets=True))
    with tempfile.TemporaryDirectory(prefix="pincal-alone-") as folder:
        path = Path(folder) / Path(robot.urdf_path).name
        path.write_bytes(data)
        loaded = load_robot(path, robot.tool_frame)
    return loaded


def as_weighted(result: CalibrationResult, models) -> list:
    """``models`` (the rows ``result`` was fitted to) with the weights the fit gave them.

    The noise level and pose rows' orientation weight of the fit (estimated
    ones included), so that base and tool are refitted as the fit placed them.
    """
    fitted = [getattr(m, "model", m) for m in result.problem.measurements]  # session wrappers off
    out = []
    for model, own in zip(models, fitted):
        weighted = replace(model, sigma=own.sigma)
        if hasattr(own, "lever"):
            weighted = replace(weighted, lever=own.lever)
        out.append(weighted)
    return out


def held_out_alone(robot: Robot, measurements, folds: int = 5, seed: int = 0, fit=None, load=urdf_alone,
                   **calibrate_options) -> Validation:
    """K-fold held-out errors of the geometry ``load`` gives from each fold's fit, base and tool refitted on the fold.

    Args:
        robot: The nominal robot.
        measurements: One measurement model or several (split into the folds of
            :func:`pincal.fit.validation.cross_validate` with the same ``seed``).
        folds: Number of folds, as for :func:`pincal.fit.validation.cross_validate`.
        seed: The folds' random split, as for :func:`pincal.fit.validation.cross_validate`.
        fit: ``fit(robot, measurements, **calibrate_options)``, the calibration
            procedure (default :func:`pincal.calibrate`).
        load: ``load(result) -> Robot``: the exported geometry read back
            (default :func:`urdf_alone`, the URDF of ``--out``).
        **calibrate_options: For ``fit``; the robust loss, re-mounted markers
            and known distances also apply to fitting base and tool.

    Returns:
        A :class:`~pincal.fit.validation.Validation` whose ``errors_alone``
        are the loaded geometry's held-out errors, ``errors_calibrated`` the
        folds' calibrations' as fitted (the whole model) and ``errors_nominal``
        the nominal URDF's, base and tool fitted on the same training rows.
    """
    fit = fit or calibrate
    models = tuple(measurements) if isinstance(measurements, (list, tuple)) else (measurements,)
    placement = {k: v for k, v in calibrate_options.items() if k in _PLACEMENT_OPTIONS}
    nominal, whole, alone, rows = [], [], [], []
    for tests in fold_parts(models, folds, seed):
        train = [m.subset(np.setdiff1d(np.arange(m.n_rows), t)) for m, t in zip(models, tests)]
        result = fit(robot, train if len(train) > 1 else train[0], **calibrate_options)
        weighted = as_weighted(result, train)
        loaded = fit_base_and_tool(load(result), weighted if len(weighted) > 1 else weighted[0], **placement)
        for model, test in zip(models, tests):
            judged = bind_one(loaded.param, model.subset(test))
            alone.append(judged.position_errors(loaded.param, loaded.phi))
            judged = bind_one(result.param, model.subset(test))
            nominal.append(judged.position_errors(result.param, result.stages[0].solver.phi))
            whole.append(judged.position_errors(result.param, result.phi))
        rows.append(np.concatenate(tests))
    return Validation(len(rows), np.concatenate(nominal), np.concatenate(whole), np.concatenate(rows),
                      np.concatenate(alone))


__all__ = ["as_weighted", "held_out_alone", "urdf_alone"]
