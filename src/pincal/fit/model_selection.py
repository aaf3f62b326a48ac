"""Which joint error model the data supports, and how wide its prior: chosen by held-out error.

Candidates: ``geometric`` (geometry and encoder offsets), ``harmonic``
(plus harmonics of each joint's reading), ``compliance`` (plus gravity
compliance, where the URDF has inertias) and ``all`` (both). Each is fitted
to all rows (the geometric stages once, then each candidate's joint error
stage) and judged by its K-fold held-out position error
(:mod:`pincal.fit.fold_refit`: one Gauss-Newton step per fold from the fit of
all rows).

The prior width of each joint error model is chosen the same way, by
widening it only while held-out error shows it helps: each single-model
candidate starts at the narrowest width of :data:`WIDTHS` (a ladder within
physical bounds, each width twice the one before) and takes the next one as
long as it lowers the held-out error by more than :data:`WIDER_GAIN`; ``all``
takes the widths its models reached. A width past a plateau is never taken:
where doubling the width no longer helps, the data have nothing more to say,
and a lower error further up would be chosen on the folds' noise (on
``tiago.csv``'s 34 rows, taking the lowest of the whole ladder made the nested
held-out error 17% worse). One fixed width cannot serve every robot: 24
one-joint sweeps of a FANUC overfit without a tight prior, while an elastic
humanoid under motion capture needs a wide one.

The rule between models: the candidate with the lowest held-out error among
those whose held-out error is at least :data:`MARGIN` below that of every
candidate they contain (``harmonic`` and ``compliance`` contain
``geometric``; ``all`` contains the three). ``geometric`` is always
eligible, so a richer model is chosen only when it predicts rows it was not
fitted to clearly better.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

from pincal.records import dataclass
from pincal.fit.calibration import calibrate_geometry
from pincal.fit.prior import DEFAULT_PRIOR
from pincal.errors import PincalError
from pincal.fit.fold_refit import held_out_rms
from pincal.model.joint_errors import Compliance, Harmonic, JointErrorModel, Payload, check_inertias
from pincal.fit.pose_weighting import WeightingChoice, effective_weighting, has_poses, reweighted, select_weighting
from pincal.fit.result import CalibrationResult
from pincal.model.robot import Robot

#: A richer model must predict held-out rows this fraction better than each model it contains.
MARGIN = 0.05
#: Prior widths tried per joint error model [rad]: harmonic coefficients (encoder eccentricity and gear
#: transmission errors of real arms run from a few hundredths of a milliradian to a few milliradians) and
#: RMS gravity deflections (stiff industrial arms to elastic humanoids), each a factor 2 apart.
WIDTHS = {"harmonic": (0.125e-3, 0.25e-3, 0.5e-3, 1e-3, 2e-3, 4e-3, 8e-3),
          "compliance": (0.25e-3, 0.5e-3, 1e-3, 2e-3, 4e-3, 8e-3)}
#: A wider prior is taken only if it lowers the held-out error by more than this fraction.
WIDER_GAIN = 0.01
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
        widths: Prior width of each of its joint error models [rad] (None: the prior's default).
    """

    name: str
    parameters: int
    rms_fitted: float
    rms_held_out: float
    widths: tuple[float | None, ...] = ()


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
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
        ladder: Every width tried of every single-model candidate (its held-out table).
        given: True if the model was given (``--model``), not chosen: only its width was.
    """

    scores: tuple[CandidateScore, ...]
    chosen: str
    result: CalibrationResult
    folds: int
    margin: float
    skipped: tuple[tuple[str, str], ...] = ()
    weighting: WeightingChoice | None = None
    ladder: tuple[CandidateScore, ...] = ()
    given: bool = False

    @property
    def chosen_widths(self) -> dict[str, float]:
        """The prior width of each joint error model of the chosen candidate [rad] (chosen ones only)."""
        return {m.name: m.width for m in self.result.param.error_models if m.width is not None}

    def as_dict(self) -> dict:
        widening = (f"each model's prior widened from the narrowest while a doubling lowers the {self.folds}-fold "
                    f"held-out RMS by more than {WIDER_GAIN:.0%}")
        rule = (f"given (--model {self.chosen}); {widening}" if self.given else
                f"lowest {self.folds}-fold held-out RMS among the models that beat every model they contain by "
                f"{self.margin:.0%}; {widening}")
        return {
            "chosen": self.chosen,
            "rule": rule,
            "folds": self.folds,
            "margin": self.margin,
            "candidates": [_score_dict(s) for s in self.scores],
            "prior_widths": [_score_dict(s) for s in self.ladder],
            "chosen_prior_widths": self.chosen_widths,
            "skipped": [{"model": name, "reason": reason} for name, reason in self.skipped],
        }


def _score_dict(score: CandidateScore) -> dict:
    out = {"model": score.name, "identifiable_parameters": score.parameters, "rms_fitted": score.rms_fitted,
           "rms_held_out": score.rms_held_out}
    if any(w is not None for w in score.widths):
        out["prior_width"] = score.widths[0] if len(score.widths) == 1 else list(score.widths)
    return out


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
    given: str | None = None,
    widths: dict[str, tuple[float, ...]] | None = None,
    **calibrate_options,
) -> ModelSelection:
    """Fit every candidate to all rows (its prior widened while it helps), judge each by its K-fold held-out error, choose.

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
        given: A candidate's name: that one is the result whatever the rule says
            (``--model NAME``); only its prior width is chosen.
        widths: The ladder per model (default :data:`WIDTHS`; without a prior
            there is nothing to choose and the models are fitted as given).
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
    if widths is None:
        widths = WIDTHS if calibrate_options.get("prior", DEFAULT_PRIOR) is not None else {}
    models = measurements if isinstance(measurements, (list, tuple)) else (measurements,)
    folds = min(folds, min(m.n_rows for m in models))
    # The weighting chosen was fitted with the geometric model: its fit is the one every candidate continues.
    geometric = choice.geometry if choice is not None else None
    if geometric is None:
        geometric = calibrate_geometry(robot, measurements, **calibrate_options)
    judge = _Judge(geometric, folds, seed, calibrate_options.get("robust"))
    scores, results, ladder, reached = [], {}, [], {}
    for candidate in tried:
        if len(candidate.models) == 1 and candidate.models[0].name in widths:
            model = candidate.models[0]
            outcome, reason, steps = _widened(judge, candidate.name, model, widths[model.name])
            ladder += steps
            if outcome is not None:
                reached[model.name] = outcome[0].widths[0]
        else:  # several models (all): each at the width its own ladder reached
            outcome, reason = judge(candidate.name, tuple(replace(m, width=reached[m.name]) if m.name in reached
                                                          else m for m in candidate.models))
        if outcome is None:
            skipped += ((candidate.name, reason),)
            continue
        scores.append(outcome[0])
        results[candidate.name] = outcome[1]
    eligible = [c for c in tried if c.name in results]
    chosen = given if given in results else choose(scores, eligible, margin)
    if given is not None and given not in results:
        raise PincalError(f"--model {given} cannot be fitted: {dict(skipped).get(given, 'not a candidate')}")
    return ModelSelection(tuple(scores), chosen, results[chosen], folds, margin, skipped, choice, tuple(ladder),
                          given is not None)


@dataclass(frozen=True, eq=False)
class _Judge:
    """Fits joint error models after the one geometric fit and scores them by their one-step held-out error."""

    geometric: object
    folds: int
    seed: int
    robust: object

    def __call__(self, name: str, models: tuple[JointErrorModel, ...]):
        """((score, result), None), or (None, why the models could not be fitted)."""
        try:
            outcome = self.geometric.continued(models)
        except PincalError as exc:
            return None, str(exc)
        held_out = held_out_rms(outcome, self.folds, self.seed, self.robust)
        score = CandidateScore(name, outcome.identifiability.n_identifiable, outcome.rms_after, held_out,
                               tuple(m.width for m in models))
        return (score, outcome), None


def _widened(judge: _Judge, name: str, model: JointErrorModel, widths: Sequence[float]):
    """``model`` widened from the narrowest of ``widths`` while a step lowers the held-out error by :data:`WIDER_GAIN`.

    Returns the reached (score, result) or None, why none could be fitted, and every step's score.
    """
    outcome, reason, steps = None, None, []
    for width in widths:
        wider, reason = judge(name, (replace(model, width=width),))
        if wider is None:
            break
        steps.append(wider[0])
        if outcome is not None and wider[0].rms_held_out >= (1.0 - WIDER_GAIN) * outcome[0].rms_held_out:
            break  # a plateau: the data have no more to say
        outcome = wider
    return outcome, reason, steps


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


__all__ = ["Candidate", "CandidateScore", "MARGIN", "MODEL_NAMES", "WIDER_GAIN", "WIDTHS", "ModelSelection", "calibrate_auto", "candidates",
           "choose", "named_candidate", "refit_chosen", "select_model"]
