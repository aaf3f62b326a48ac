"""An identified model on a new recording: predicted torques at every sample, and the held-out figures.

``pincal validate DYN.json --data RECORDING.csv --predictions P.csv``: the
recording goes through the report's signal stage (its cut-off), the model
predicts the joint torque at every recorded instant, and P.csv holds
``time`` and, per chain joint, ``<joint>.measured`` and ``<joint>.predicted``
[N m, N], one row per sample. The RMS figures leave out one cut-off period
at each end of the recording's pieces (filter transients), as the
identification's held-out figures do.
"""

from __future__ import annotations

import numpy as np

from pincal.records import dataclass
from pincal.dynamics.fit_rows import filtered_predictions
from pincal.dynamics.recording import TorqueRecording
from pincal.dynamics.report_file import StoredModel
from pincal.dynamics.recording_checks import check_recording
from pincal.dynamics.signal_checks import SignalChecks, check_signals
from pincal.dynamics.signals import Motion, process
from pincal.dynamics.validation import HeldOutPart, Validation, validate


@dataclass(frozen=True, eq=False)
class Replay:
    """Predictions of a stored model on one recording.

    Attributes:
        times: (N,) every recorded instant [s].
        measured: (N, n) the recorded torques (gain-corrected) [N m, N].
        predicted: (N, n) the model's torques there.
        validation: The figures (identified, and the nominal URDF with its offsets).
        checks: What is wrong with the recording's signals.
    """

    times: np.ndarray
    measured: np.ndarray
    predicted: np.ndarray
    validation: Validation
    checks: SignalChecks


def replay(stored: StoredModel, recording: TorqueRecording) -> Replay:
    """Predict ``recording``'s torques with ``stored`` (see the module's docstring)."""
    check_recording(stored.robot, recording)
    regressor = stored.regressor
    processed = process(recording, stored.filter, stored.filter.cutoff)
    checks = check_signals(recording, processed, tuple(j.prismatic for j in stored.robot.chain))
    scored = processed.scored
    usable = ~checks.unusable
    thetas = [stored.nominal, stored.theta]
    predicted = dict(zip(("nominal", "identified"), regressor.predict_many(thetas, scored, recording.payload)))
    smoothed = dict(zip(("nominal", "identified"),
                        filtered_predictions(regressor, thetas, processed, recording.payload)))
    if scored.model_torques is not None:
        predicted["controller"] = scored.model_torques
    part = HeldOutPart(recording.source, scored, regressor.corrected(stored.theta, scored.torques),
                       regressor.corrected(stored.theta, scored.filtered_torques), predicted, usable, smoothed)
    units = tuple("N" if j.prismatic else "N m" for j in stored.robot.chain)
    validation = validate([part], stored.robot.joint_names, units, f"{recording.source} (a recording the fit did "
                          "not see)")
    every = _every_instant(recording, processed.grid)
    predicted = regressor.predict(stored.theta, every, recording.payload)
    measured = regressor.corrected(stored.theta, recording.torques)
    return Replay(recording.times, measured, predicted, validation, checks)


def predictions_csv(joint_names: tuple[str, ...], replay_: Replay) -> bytes:
    """P.csv: ``time``, then ``<joint>.measured`` and ``<joint>.predicted`` per chain joint (empty where not recorded)."""
    header = ["time"] + [f"{j}.{kind}" for j in joint_names for kind in ("measured", "predicted")]
    lines = [",".join(header)]
    for k, t in enumerate(replay_.times):
        cells = [repr(float(t))]
        for j in range(len(joint_names)):
            measured = replay_.measured[k, j]
            cells += ["" if np.isnan(measured) else repr(float(measured)), repr(float(replay_.predicted[k, j]))]
        lines.append(",".join(cells))
    return ("\n".join(lines) + "\n").encode()


def _every_instant(recording: TorqueRecording, grid: Motion) -> Motion:
    """The filtered motion at every recorded instant (linear interpolation on the filtered grid)."""
    times = recording.times

    def at(values: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(times, grid.times, values[:, k]) for k in range(values.shape[1])], axis=1)

    return Motion(times, at(grid.q), at(grid.qd), at(grid.qdd), recording.torques)
