"""Held-out torques: how well each model predicts samples no fit has seen.

Held out by default: a separate recording when one is given, otherwise
the last quarter of each recording (a later time block, filtered on its
own); never a training row. Scored at the recorded instants against the
raw recorded torque (``rms``), and in the band the fit sees
(``rms_filtered``: recorded and predicted torques both low-pass filtered
as the fit's were, so that what neither the measurement's noise nor a
sharp Coulomb reversal puts above the cut-off counts; FIGAROH's published
figures compare filtered torques too). Per joint, in N m (N)
and in % of the recorded signal's RMS, for every model given: the nominal
URDF (with its torque offsets fitted on the training rows), the
identified model, plain least squares, and the controller's own model
torque where the recording carries it.
"""

from __future__ import annotations

import numpy as np

from pincal.records import dataclass
from pincal.dynamics.signals import Motion


@dataclass(frozen=True, eq=False)
class HeldOutPart:
    """One held-out block: its samples, what each model predicts there, which joints are scored.

    Attributes:
        source: The recording (and rows) it comes from.
        motion: Its scored samples (recorded instants, raw and filtered torques).
        measured: (M, n) the recorded torques, gain-corrected where gains were identified [N m, N].
        filtered: (M, n) the same, filtered as the fit's.
        predictions: Model name -> (M, n) predicted torques.
        filtered_predictions: Model name -> (M, n) the predicted torques filtered as the fit's.
        scored: (n,) the joints whose torque is scored here.
    """

    source: str
    motion: Motion
    measured: np.ndarray
    filtered: np.ndarray
    predictions: dict[str, np.ndarray]
    scored: np.ndarray
    filtered_predictions: dict[str, np.ndarray] | None = None


@dataclass(frozen=True)
class JointScore:
    """One joint's held-out errors.

    Attributes:
        joint: Its name.
        unit: ``N m`` or ``N``.
        samples: Scored samples.
        signal_rms: RMS of the recorded torque.
        rms: Model -> RMS of recorded minus predicted.
        rms_filtered: Model -> the same against the filtered torque.
    """

    joint: str
    unit: str
    samples: int
    signal_rms: float
    rms: dict[str, float]
    rms_filtered: dict[str, float]

    def percent(self, model: str) -> float:
        return 100.0 * self.rms[model] / self.signal_rms if self.signal_rms > 0 else float("nan")


@dataclass(frozen=True)
class Validation:
    """The held-out figures: what was held out, and each scored joint's errors."""

    description: str
    parts: tuple[HeldOutPart, ...]
    joints: tuple[JointScore, ...]
    models: tuple[str, ...]

    def score(self, joint: str) -> JointScore:
        return next(s for s in self.joints if s.joint == joint)

    def normalised(self, model: str) -> float:
        """The mean over the scored joints of (RMS / signal RMS)^2: one number to compare models by."""
        values = [(s.rms[model] / s.signal_rms) ** 2 for s in self.joints if s.signal_rms > 0]
        return float(np.mean(values)) if values else float("nan")

    def worse_joints(self, model: str, reference: str) -> list[str]:
        return [s.joint for s in self.joints if s.rms[model] > s.rms[reference]]


def validate(parts: list[HeldOutPart], joint_names: tuple[str, ...], units: tuple[str, ...],
             description: str) -> Validation:
    """Pool the held-out parts into per-joint scores (a joint is scored where any part scores it)."""
    models = tuple(dict.fromkeys(m for part in parts for m in part.predictions))
    scores = []
    for k, (joint, unit) in enumerate(zip(joint_names, units)):
        used = [part for part in parts if part.scored[k]]
        if not used:
            continue
        measured = np.concatenate([part.measured[:, k] for part in used])
        filtered = np.concatenate([part.filtered[:, k] for part in used])
        rms, rms_filtered = {}, {}
        for model in models:
            if not all(model in part.predictions for part in used):
                continue
            predicted = np.concatenate([part.predictions[model][:, k] for part in used])
            smoothed = np.concatenate([(part.filtered_predictions or part.predictions).get(
                model, part.predictions[model])[:, k] for part in used])
            rms[model] = _rms(measured - predicted)
            rms_filtered[model] = _rms(filtered - smoothed)
        scores.append(JointScore(joint, unit, len(measured), _rms(measured), rms, rms_filtered))
    return Validation(description, tuple(parts), tuple(scores), models)


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values**2))) if len(values) else float("nan")
