"""Fit rows: the regressor filtered in time as the torques were, then decimated ("parallel filtering").

The fit's target is the recorded torque through the zero-phase low-pass
``F``: ``F(tau) = F(Y(q, qd, qdd) theta) = F(Y) theta`` exactly, whatever
the model's nonlinearity, because ``F`` is linear and ``theta`` constant.
So each regressor column is filtered along time like the torques
(``Y`` built from the filtered motion, whose content lies far below the
cut-off), and only then decimated to the fit rows. Without it, what the
torques hold above the cut-off (products of velocities, the sharp Coulomb
sign at each reversal) is filtered on one side of the equation and not
on the other, and biases the parameters.

Every column a joint's torque depends on is filtered alike (even those
linear in the filtered motion, so that structural dependencies between
columns, a rotor inertia's and a body's on a vertical first axis, stay
exact), except the drive-gain columns: they are the recorded torques,
filtered already.

The regressor is evaluated and filtered on every ``stride``-th grid sample
(:attr:`pincal.dynamics.signals.Processed.stride`: twelve samples per
cut-off period, more than its content needs), in chunks of about
``CHUNK`` samples, each widened by ``OVERLAP_PERIODS`` cut-off periods on
both sides (the filter's response has died out there), so memory stays
bounded however long the recording.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from pincal.dynamics.recording import Payload
from pincal.dynamics.regressor import TorqueRegressor
from pincal.dynamics.signals import Motion, Processed, lowpass

#: Grid samples per chunk (before widening).
CHUNK = 4096
#: Widening of each chunk at both ends, in cut-off periods.
OVERLAP_PERIODS = 6.0


def fit_blocks(regressor: TorqueRegressor, processed: Processed,
               payload: Payload | None = None) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """``(Y, target)`` blocks of the fit rows: (m, n, p) filtered regressor and (m, n) filtered torques minus a
    known payload's (filtered) torques."""
    stride = processed.stride
    rate, cutoff, order = processed.rate / stride, processed.cutoff, processed.order
    overlap = int(math.ceil(OVERLAP_PERIODS * rate / cutoff)) * stride
    per_chunk = max(1, CHUNK * stride // processed.decimation)
    nonlinear = _nonlinear_columns(regressor)
    steps = _step_columns(regressor)
    for grid, rows in zip(processed.piece_grids, processed.fit_rows):
        phase = int(rows[0]) % stride
        for start in range(0, len(rows), per_chunk):
            chosen = rows[start:start + per_chunk]
            first = max(phase, int(chosen[0]) - overlap)
            last = min(grid.n_samples, int(chosen[-1]) + 1 + overlap)
            window = _window(grid, np.arange(first, last, stride))
            matrix, known = regressor.matrix_and_known(window, payload)
            flat = matrix.reshape(len(matrix), -1)
            flat[:, nonlinear] = lowpass(flat[:, nonlinear], rate, cutoff, order)
            local = (chosen - first) // stride
            known = lowpass(known, rate, cutoff, order) if np.any(known) else known
            rows_matrix = matrix[local]
            if stride > 1 and len(steps[0]):
                rows_matrix.reshape(len(local), -1)[:, steps[0]] = _steps_at_full_rate(
                    regressor, grid, first, last, chosen, steps, processed)
            yield rows_matrix, grid.torques[chosen] - known[local]


def _step_columns(regressor: TorqueRegressor) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The Coulomb columns, whose smooth sign steps within a few milliseconds at each reversal: their flattened
    (joint, column) indices, each one's motor, and its gear factor ``G[motor, joint]``."""
    p, gear = regressor.n_parameters, regressor.transmission.gear
    picked = [(j * p + k, c.drive, gear[c.drive, j]) for j in range(regressor.n_joints)
              for k in regressor.support(j) if (c := regressor.columns[k]).kind == "coulomb"]
    index, motor, factor = (np.array(v) for v in zip(*picked)) if picked else (np.zeros(0, int),) * 3
    return index.astype(int), motor.astype(int), factor.astype(float)


def _steps_at_full_rate(regressor: TorqueRegressor, grid: Motion, first: int, last: int, chosen: np.ndarray,
                        steps, processed: Processed) -> np.ndarray:
    """The Coulomb columns at the fit rows, built and filtered on every grid sample as the torques were.

    On the sub-grid the step of each reversal would fall up to ``stride`` samples from where the torques
    have it; what the filter leaves of that misplaced step biased the friction and the parameters that
    share its rows (0.8 standard deviations at 0.2 N m on a planned UR10 trajectory).
    """
    _, motor, factor = steps
    features = regressor.coulomb_features(grid.qd[first:last])
    columns = lowpass(features[:, motor] * factor, processed.rate, processed.cutoff, processed.order)
    return columns[chosen - first]


def _nonlinear_columns(regressor: TorqueRegressor) -> np.ndarray:
    """Indices, in the flattened (joint, column) regressor, of the columns to filter: those that can be
    nonzero (the joint's support), but the drive gains'."""
    p = regressor.n_parameters
    out = []
    for j in range(regressor.n_joints):
        for k in regressor.support(j):
            if regressor.columns[k].kind != "gain":
                out.append(j * p + k)
    return np.array(out, dtype=int)


def _window(grid: Motion, pick: np.ndarray) -> Motion:
    return Motion(grid.times[pick], grid.q[pick], grid.qd[pick], grid.qdd[pick], grid.torques[pick])


def filtered_predictions(regressor: TorqueRegressor, thetas: list[np.ndarray], processed: Processed,
                         payload: Payload | None = None) -> list[np.ndarray]:
    """Each parameter vector's torques on the filtered grid, low-pass filtered there as the torques were,
    at the scored instants (:attr:`~pincal.dynamics.signals.Processed.scored`): (M, n) each."""
    scored = processed.scored.times
    out = [np.empty((len(scored), regressor.n_joints)) for _ in thetas]
    for grid in processed.piece_grids:
        inside = (scored >= grid.times[0]) & (scored <= grid.times[-1])
        if not inside.any():
            continue
        predicted = regressor.predict_many(thetas, grid, payload)
        for k, values in enumerate(predicted):
            smooth = lowpass(values, processed.rate, processed.cutoff, processed.order)
            out[k][inside] = np.stack([np.interp(scored[inside], grid.times, smooth[:, j])
                                       for j in range(regressor.n_joints)], axis=1)
    return out
