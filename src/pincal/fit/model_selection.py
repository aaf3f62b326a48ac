"""Which joint error model the data supports: chosen by held-out error, richer only when clearly better.

Candidates: ``geometric`` (geometry and encoder offsets), ``harmonic``
(plus harmonics of each joint's reading), ``compliance`` (plus gravity
compliance, where the URDF has inertias) and ``all`` (both). Each is fitted
to all rows (the geometric stages once, then each candidate's joint error
stage) and judged by its K-fold held-out position error
(:mod:`pincal.fit.fold_refit`: one Gauss-Newton step per fold from the fit of
all rows). The rule: the candidate with the lowest held-out error among
those whose held-out error is at least :data:`MARGIN` below that of every
candidate they contain (``harmonic`` and ``compliance`` contain
``geometric``; ``all`` contains the three). ``geometric`` is always
eligible, so a richer model is chosen only when it predicts rows it was not
fitted to clearly better.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from pincal.fit.calibration import calibrate_geometry_then
from pincal.errors import PincalError
from pincal.fit.fold_refit import one_step_cross_validation
from pincal.model.joint_errors import Compliance, Harmonic, JointErrorModel, Payload, check_inertias
from pincal.fit.pose_weighting import WeightingChoice, effective_weighting, has_poses, reweighted, select_weighting
from pincal.fit.result import CalibrationResult
from pincal.model.robot import Robot

#: A richer model must predict held-out rows this fraction better than each model it contains.
MARGIN = 0.05
#: Folds of the held-out error that decides.
FOLDS = 5
#: The model names of ``--model``.
MODEL_NAMES = ("geometric", "harmonic", "compliance", "all", "auto")


@dataclass(frozen=True)
class Candidate:
    """A model to choose from.

    Attributes:
        name: ``"geometric"``, ``"harmonic"``, ``"compliance"`` or ``"all"``.
        models: Its joint error models (none for geometric).
        contains: The candidates it extends.
    """

    name: str
    models: tuple[JointErrorModel, ...]
    contains: tuple[str, ...]


@dataclass(frozen=True)
class CandidateScore:
    """How one candidate did.

    Attributes:
        name: The candidate.
        parameters: Parameters the data identifies in its fit of all rows.
        rms_fitted: RMS position error on the rows it was fitted to [m].
        rms_held_out: K-fold held-out RMS position error [m].
    """

    name: str
    parameters: int
    rms_fitted: float
    rms_held_out: float


@dataclass(frozen=True)
class ModelSelection:
    """The candidates' held-out errors and the choice.

    Attributes:
        scores: One per candidate tried, simplest first.
        chosen: The chosen candidate's name.
        result: Its calibration on all rows.
        folds: Folds of the held-out errors.
        margin: The margin of the rule.
        skipped: (candidate, reason) of candidates that could not be tried.
        weighting: How pose rows' orientations were weighed
            (:class:`~pincal.fit.pose_weighting.WeightingChoice`), None without pose rows.
    """

    scores: tuple[CandidateScore, ...]
    chosen: str
    result: CalibrationResult
    folds: int
    margin: float
    skipped: tuple[tuple[str, str], ...] = ()
    weighting: WeightingChoice | None = None

    def as_dict(self) -> dict:
        return {
            "chosen": self.chosen,
            "rule": f"lowest {self.folds}-fold held-out RMS among the models that beat every model they contain "
                    f"by {self.margin:.0%}",
            "folds": self.folds,
            "margin": self.margin,
            "candidates": [{"model": s.name, "identifiable_parameters": s.parameters, "rms_fitted": s.rms_fitted,
                            "rms_held_out": s.rms_held_out} for s in self.scores],
            "skipped": [{"model": name, "reason": reason} for name, reason in self.skipped],
        }


def candidates(robot: Robot, payload: Payload = Payload(), harmonic_order: int = 1) -> tuple[tuple[Candidate, ...], tuple[tuple[str, str], ...]]:
    """The candidates for ``robot``, and those that cannot be tried with the reason (compliance without inertias)."""
    harmonic, compliance = Harmonic(harmonic_order), Compliance(payload)
    out = [Candidate("geometric", (), ()), Candidate("harmonic", (harmonic,), ("geometric",))]
    try:
        check_inertias(robot)
        loaded = bool(compliance.terms(robot))
        reason = "gravity loads no revolute joint of the chain"
    except PincalError as exc:
        loaded, reason = False, str(exc)
    if not loaded:
        return tuple(out), (("compliance", reason), ("all", reason))
    out += [Candidate("compliance", (compliance,), ("geometric",)),
            Candidate("all", (harmonic, compliance), ("geometric", "harmonic", "compliance"))]
    return tuple(out), ()


def named_candidate(name: str, robot: Robot, payload: Payload = Payload(), harmonic_order: int = 1) -> Candidate:
    """The candidate called ``name`` (not ``auto``).

    Raises:
        RobotError / PincalError: It cannot be used on this robot (compliance without inertias).
    """
    tried, skipped = candidates(robot, payload, harmonic_order)
    for candidate in tried:
        if candidate.name == name:
            return candidate
    reason = dict(skipped).get(name)
    if reason is None:
        raise ValueError(f"unknown model {name!r} (one of {', '.join(MODEL_NAMES)})")
    raise PincalError(f"--model {name} cannot be used: {reason}")


def choose(scores: Sequence[CandidateScore], tried: Sequence[Candidate], margin: float = MARGIN) -> str:
    """The rule of the module docstring."""
    held = {s.name: s.rms_held_out for s in scores}
    contained = {c.name: c.contains for c in tried}
    for name in sorted(held, key=held.get):
        if all(held[name] <= (1.0 - margin) * held[other] for other in contained[name] if other in held):
            return name
    return "geometric"


def select_model(
    robot: Robot,
    measurements,
    tried: Sequence[Candidate] | None = None,
    folds: int = FOLDS,
    margin: float = MARGIN,
    seed: int = 0,
    weighting: str = "auto",
    **calibrate_options,
) -> ModelSelection:
    """Fit every candidate to all rows, judge each by its K-fold held-out error, choose by the rule.

    With pose rows, how their orientations weigh is decided first, on the
    geometric model (:func:`pincal.fit.pose_weighting.select_weighting`, the same
    margin), and every candidate is fitted with it.

    Args:
        robot: The robot.
        measurements: The measurement model(s), as for :func:`pincal.calibrate`.
        tried: The candidates (default: :func:`candidates` without payload).
        folds: Folds of the held-out error (fewer when a measurement model has fewer rows).
        margin: See :data:`MARGIN`.
        seed: Seed of the assignment of rows to folds.
        weighting: Pose rows' orientation weight: ``auto`` (chosen by held-out
            error; stated when the noise is not estimated), ``stated`` (the
            levers as given) or ``estimated`` (from the residuals).
        **calibrate_options: As for :func:`pincal.calibrate` (prior, robust, noise, options...).
    """
    skipped: tuple[tuple[str, str], ...] = ()
    choice = None
    weighting = effective_weighting(weighting, calibrate_options.get("noise", "estimate"))
    if has_poses(measurements) and weighting != "stated":
        choice = select_weighting(robot, measurements, folds, margin, seed, weighting, **calibrate_options)
        measurements = reweighted(measurements, choice.lever_factor)
    if tried is None:
        tried, skipped = candidates(robot)
    tried = tuple(tried)
    models = measurements if isinstance(measurements, (list, tuple)) else (measurements,)
    folds = min(folds, min(m.n_rows for m in models))
    outcomes = calibrate_geometry_then(robot, measurements, [c.models for c in tried], **calibrate_options)
    robust = calibrate_options.get("robust")
    scores, results = [], {}
    for candidate, outcome in zip(tried, outcomes):
        if isinstance(outcome, PincalError):
            skipped += ((candidate.name, str(outcome)),)
            continue
        results[candidate.name] = outcome
        held_out = one_step_cross_validation(outcome, folds, seed, robust).rms_calibrated
        scores.append(CandidateScore(candidate.name, outcome.identifiability.n_identifiable, outcome.rms_after, held_out))
    eligible = [c for c in tried if c.name in results]
    chosen = choose(scores, eligible, margin)
    return ModelSelection(tuple(scores), chosen, results[chosen], folds, margin, skipped, choice)


def refit_chosen(models: Sequence[JointErrorModel], weighting: WeightingChoice | None = None):
    """``refit(robot, measurements, **options)``: the chosen model fitted to other rows (for cross-validation).

    An estimated orientation weight is estimated again on those rows (the
    procedure, not the number from all rows).
    """
    from pincal.fit.calibration import calibrate
    from pincal.fit.pose_weighting import estimate_lever

    def refit(robot, data, **options):
        if weighting is not None and weighting.chosen == "estimated":
            return estimate_lever(calibrate, robot, data, joint_errors=models, **options)[0]
        return calibrate(robot, data, joint_errors=models, **options)

    return refit


def calibrate_auto(robot: Robot, measurements, tried: Sequence[Candidate] | None = None, **calibrate_options) -> CalibrationResult:
    """The calibration of the model :func:`select_model` chooses (for :func:`pincal.fit.validation.cross_validate`'s ``fit``)."""
    return select_model(robot, measurements, tried, **calibrate_options).result


__all__ = ["Candidate", "CandidateScore", "MARGIN", "MODEL_NAMES", "ModelSelection", "calibrate_auto", "candidates",
           "choose", "named_candidate", "refit_chosen", "select_model"]
