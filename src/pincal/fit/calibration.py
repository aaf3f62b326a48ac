"""Calibrate a robot from measurements: registration, stages, uncertainty.

The flow is one way: robot -> parametrisation -> measurement models ->
problem -> (registration, identifiability, staged solves) -> result.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from pincal.records import dataclass
from pincal.errors import DataError, IdentifiabilityError, PincalError
from pincal.fit.gauge import first_axis_turn
from pincal.fit.identifiability import (RANK_TOLERANCE, Identifiability)
from pincal.fit.local_blocks import local_family
from pincal.fit.noise_level import NoiseLevel
from pincal.fit.prior import DEFAULT_PRIOR, Prior
from pincal.fit.problem import CalibrationProblem
from pincal.fit.result import CalibrationResult, StageResult
from pincal.fit.robust import RobustLoss, RobustProblem
from pincal.fit.sessions import bind, campaign_parametrisation, check_campaign
from pincal.fit.solver import SolverOptions, solve
from pincal.fit.stage_identifiability import check_redundancy, stage_identifiability
from pincal.fit.stages import BASE_AND_TOOL, DEFAULT_STAGES, FULL, JOINT_ERRORS, OFFSETS, Stage  # noqa: F401
from pincal.fit.start import initial_campaign
from pincal.fit.weak_directions import NoiseLevelTest
from pincal.measurements import MeasurementModel, PointDistance, is_kind
from pincal.model.joint_errors import JointErrorModel
from pincal.model.parametrisation import Parametrisation
from pincal.model.robot import Robot


NOISE_ROUNDS = 4


@dataclass(frozen=True, eq=False)  # a record of one run: compared by identity
class _Settings:
    """How a calibration is solved (the arguments of :func:`calibrate` that do not change between stages)."""

    options: SolverOptions
    rank_tolerance: float
    prior: Prior | None
    robust: RobustLoss | None
    noise: str
    known_distances: tuple[PointDistance, ...] = ()


@dataclass(frozen=True, eq=False)
class _FitState:
    """A calibration between stages: where it is, and what the stages so far found."""

    param: Parametrisation
    phi: np.ndarray
    level: NoiseLevel
    stages: tuple[StageResult, ...] = ()
    identifiability: Identifiability | None = None
    target: object = None
    scale_seen: bool = True
    n_free: int = 0
    held: bool = False


def calibrate(
    robot: Robot,
    measurements: MeasurementModel | Sequence[MeasurementModel],
    stages: tuple[Stage, ...] = DEFAULT_STAGES,
    options: SolverOptions = SolverOptions(),
    rank_tolerance: float = RANK_TOLERANCE,
    prior: Prior | None = DEFAULT_PRIOR,
    robust: RobustLoss | None = None,
    noise: str = "estimate",
    joint_errors: Sequence[JointErrorModel] = (),
    remounted: bool = False,
    known_distances: Sequence[PointDistance] = (),
) -> CalibrationResult:
    """Estimate the robot's geometry, base placement and marker points (and joint errors, if asked for).

    Args:
        robot: The robot and its chain (nominal geometry).
        measurements: One measurement model, or several (instruments with
            different noise, other kinds, other sessions: each model names
            its session; models of several sessions share the joint geometry
            and each session gets its own measurement frame placement).
        stages: Solves in sequence; the first must free only base and tool
            (its result is the nominal model's best fit, ``rms_before``).
        options: Solver stopping rules.
        rank_tolerance: Relative rank tolerance for identifiability.
        prior: Gaussian prior on the joint parameters around nominal (None:
            the data alone). It decides nothing that the data identifies
            well, and keeps weakly identified directions at realistic values.
            Joint parameters that the data pins down less well than the prior
            (:mod:`pincal.fit.weak_directions`) are named as weak and left to it;
            without a prior they are held at nominal (judged against
            :data:`~pincal.fit.prior.DEFAULT_PRIOR`'s tolerances).
        robust: A robust loss (None: least squares). Rows beyond its
            threshold at the solution are reported as outliers.
        noise: ``"estimate"`` (default): the noise level comes from the
            residuals, iterated with the fit, and the models' stated noises
            are relative weights; ``"stated"``: the weights as stated, the
            covariance scaled by the residuals; ``"known"``: as stated for both.
        joint_errors: Joint error models (:mod:`pincal.model.joint_errors`: harmonics,
            compliance): after the geometric stages, one more stage frees their
            weights with everything else (compliances bounded below by zero).
            The result is the geometric calibration continued by that stage
            (:func:`add_joint_errors`).
        remounted: The markers (and measured frames) were re-mounted between
            sessions: each session gets its own marker points and frames.
        known_distances: Known distances between fixed points (they fix the scale).

    Raises:
        DataError: Too few measurements for the parameters, or to estimate the noise.
        IdentifiabilityError: The data identifies no geometric parameter.
    """
    settings = _Settings(options, rank_tolerance, prior, robust, noise, tuple(known_distances))
    state = _geometry(robot, _as_models(measurements), stages, settings, remounted)
    geometric = _finish(state, settings)
    if not joint_errors:
        return geometric
    return replace(_finish(_with_joint_errors(state, joint_errors, settings), settings), geometric=geometric)


@dataclass(frozen=True, eq=False)
class GeometricFit:
    """A geometric calibration, and its continuation by joint error models (each from the same geometric state).

    Attributes:
        result: The geometric calibration (what ``--model geometric`` gives).
    """

    result: CalibrationResult
    _state: _FitState
    _settings: _Settings

    def continued(self, models: Sequence[JointErrorModel]) -> CalibrationResult:
        """The calibration with ``models``' stage after the geometry (as :func:`calibrate` with ``joint_errors``).

        Raises:
            PincalError: Their stage cannot be solved (too few measurements for the weights, say).
        """
        if not models:
            return self.result
        return replace(_finish(_with_joint_errors(self._state, models, self._settings), self._settings),
                       geometric=self.result)


def calibrate_geometry(
    robot: Robot,
    measurements: MeasurementModel | Sequence[MeasurementModel],
    stages: tuple[Stage, ...] = DEFAULT_STAGES,
    options: SolverOptions = SolverOptions(),
    rank_tolerance: float = RANK_TOLERANCE,
    prior: Prior | None = DEFAULT_PRIOR,
    robust: RobustLoss | None = None,
    noise: str = "estimate",
    remounted: bool = False,
    known_distances: Sequence[PointDistance] = (),
) -> GeometricFit:
    """The geometric stages of :func:`calibrate` (same arguments), solved once for any joint error models after them.

    What model selection needs: every candidate continues the one geometric fit.

    Raises:
        DataError, IdentifiabilityError: As :func:`calibrate`.
    """
    settings = _Settings(options, rank_tolerance, prior, robust, noise, tuple(known_distances))
    geometry = _geometry(robot, _as_models(measurements), stages, settings, remounted)
    return GeometricFit(_finish(geometry, settings), geometry, settings)


def calibrate_geometry_then(
    robot: Robot,
    measurements: MeasurementModel | Sequence[MeasurementModel],
    candidates: Sequence[Sequence[JointErrorModel]],
    **calibrate_options,
) -> list[CalibrationResult | PincalError]:
    """One geometric calibration, continued by each set of joint error models in ``candidates``.

    The same as :func:`calibrate` with ``joint_errors=candidate`` for each
    candidate (an empty one is the geometric result), with the geometric
    stages solved once for all. The other arguments are those of
    :func:`calibrate_geometry`.

    Returns:
        Per candidate its result, or the error that stopped its joint error
        stage (too few measurements for its weights, say). Errors of the
        geometric stages are raised.
    """
    geometric = calibrate_geometry(robot, measurements, **calibrate_options)
    out: list[CalibrationResult | PincalError] = []
    for candidate in candidates:
        try:
            out.append(geometric.continued(candidate))
        except PincalError as exc:
            out.append(exc)
    return out


def fit_base_and_tool(
    robot: Robot,
    measurements: MeasurementModel | Sequence[MeasurementModel],
    options: SolverOptions = SolverOptions(),
    robust: RobustLoss | None = None,
    remounted: bool = False,
    known_distances: Sequence[PointDistance] = (),
) -> CalibrationResult:
    """The robot's geometry as it is, with only the outside world fitted: base, tool, planes, points.

    What a user does with a URDF (or any geometry) loaded alone: place the
    instrument and the markers on it. The result's ``rms_before`` and
    ``rms_after`` are that fit's; the measurements keep their weights as
    given (the noise level is not estimated: only the relative weights
    matter for where base and tool land).
    """
    settings = _Settings(options, RANK_TOLERANCE, None, robust, "known", tuple(known_distances))
    state = _geometry(robot, _as_models(measurements), (BASE_AND_TOOL,), settings, remounted, check_joints=False)
    return _finish(state, settings)


def _geometry(robot: Robot, models: tuple, stages: tuple[Stage, ...], settings: _Settings, remounted: bool,
              check_joints: bool = True) -> _FitState:
    """The geometric stages from the closed-form start."""
    check_campaign(models, settings.known_distances)
    param = campaign_parametrisation(robot, models, remounted)
    param, phi = initial_campaign(param, models)
    state = _run_stages(_FitState(param, phi, NoiseLevel.of(settings.noise, models)), stages, settings, first=True)
    if check_joints and not any(state.identifiability.identified[s].any() for s in param.joint_slices):
        raise IdentifiabilityError("the data identifies no joint parameter: the configurations are too few or too alike")
    return state


def _with_joint_errors(state: _FitState, models: Sequence[JointErrorModel], settings: _Settings) -> _FitState:
    """The geometric state carried into a parametrisation with joint errors, and their stage solved."""
    param = state.param.with_joint_errors(models)  # the same parameters, the weights appended (held at zero so far)
    held = np.zeros(param.size - state.param.size, bool)
    carried = tuple(
        StageResult(s.name, np.concatenate([s.free, held]), replace(s.solver, phi=param.transfer(state.param, s.solver.phi)))
        for s in state.stages
    )
    moved = replace(state, param=param, phi=param.transfer(state.param, state.phi), stages=carried)
    return _run_stages(moved, (JOINT_ERRORS,), settings, first=False)


def _run_stages(state: _FitState, stages: tuple[Stage, ...], settings: _Settings, first: bool) -> _FitState:
    """Solve ``stages`` in order from ``state`` (``first``: the very first stage is among them)."""
    param, phi, level = state.param, state.phi, state.level
    prior, noise = settings.prior, settings.noise
    tolerances = (prior or DEFAULT_PRIOR).sigmas(param)
    readings = np.concatenate([m.joint_positions for m in level.models])
    results, identifiability, target = list(state.stages), state.identifiability, state.target
    family = local_family(param)  # many markers (planes, points): eliminated from the normal equations
    scale_seen, n_free, held = state.scale_seen, state.n_free, state.held
    for k, stage in enumerate(stages):
        opening = first and k == 0
        last = k == len(stages) - 1
        # Re-estimating changes the weights (estimate) or what is held (no prior): else once is enough.
        again = noise == "estimate" or (noise == "stated" and prior is None)
        for round_ in range(NOISE_ROUNDS if last and again else 1):
            changed = False
            if not opening:
                level, changed = level.update(param, phi, n_free, settings.robust)
            # Weak parameters are held (no prior) only on a noise level measured with them free:
            # a level taken from an earlier stage's residuals is inflated, and holding on it would keep it so.
            hold = prior is None and last and (round_ > 0 or noise == "known")
            if round_ > 0 and not changed and not (hold and not held and identifiability.weak):
                break
            known = settings.known_distances + bind(param, _intrinsics_priors(level.models))
            problem = CalibrationProblem(param, bind(param, level.models), prior, known, family)
            candidates = stage.candidates(param)
            test = None if opening else NoiseLevelTest(tolerances, readings, level.ratio, hold)
            turn = first_axis_turn(param, candidates)
            problem, identifiability, gauge = stage_identifiability(problem, phi, candidates, settings.rank_tolerance, test,
                                                        () if turn is None else (turn,))
            check_redundancy(problem, identifiability, stage)
            if hold:
                phi = _weak_at_nominal(param, phi, identifiability)
            target = RobustProblem.at(problem, settings.robust, phi) if settings.robust else problem
            solved, identifiability = _solve_bounded(target, phi, identifiability, settings.options, gauge)
            name = stage.name if round_ == 0 else f"{stage.name} (noise re-estimated{'' if round_ == 1 else f', {round_}'})"
            results.append(StageResult(name, identifiability.free, solved))
            phi, scale_seen, n_free, held = solved.phi, gauge is None, identifiability.n_identifiable, hold
    return _FitState(param, phi, level, tuple(results), identifiability, target, scale_seen, n_free, held)


def _intrinsics_priors(models: Sequence) -> tuple:
    """The camera files held as priors on their sessions' intrinsics (none without image rows)."""
    if not any(is_kind(m, "ImagePoints") for m in models):
        return ()
    from pincal.measurements.intrinsics import intrinsics_priors

    return intrinsics_priors(models)


def _solve_bounded(target, phi: np.ndarray, identifiability: Identifiability, options: SolverOptions, gauge):
    """Solve; free parameters that end below their lower bound (compliances: zero) are put on it, held, and the rest re-solved.

    Returns the solver's outcome and the identifiability with the bounded
    parameters no longer free (their covariance is then zero, and they are named).
    """
    param = target.param
    lower = param.lower_bounds()
    solved = solve(target, phi, identifiability.free, options, gauge)
    bounded: list[str] = list(identifiability.at_bound)
    while True:
        below = identifiability.free & (solved.phi < lower)
        if not below.any():
            return solved, identifiability
        start = solved.phi.copy()
        start[below] = lower[below]
        bounded += [param.names[i] for i in np.flatnonzero(below)]
        identifiability = replace(identifiability, free=identifiability.free & ~below, at_bound=tuple(bounded))
        solved = solve(target, start, identifiability.free, options, gauge)


def _finish(state: _FitState, settings: _Settings) -> CalibrationResult:
    """The result of a finished fit (outliers settled first with a robust loss)."""
    target, phi, stages = state.target, state.phi, state.stages
    if settings.robust:
        target, phi, last = _settle_outliers(target, phi, stages[-1], settings.options)
        stages = stages[:-1] + (last,)
    result = CalibrationResult.from_solution(
        target, phi, state.identifiability, stages, settings.noise == "known", state.scale_seen
    )
    return replace(result, noise_mode=settings.noise)


def _weak_at_nominal(param: Parametrisation, phi: np.ndarray, identifiability: Identifiability) -> np.ndarray:
    """``phi`` with the weak parameters back at nominal (where they are held)."""
    weak = [param.index(w.name) for w in identifiability.weak]
    phi = phi.copy()
    phi[weak] = param.nominal[weak]
    return phi


def _settle_outliers(target: RobustProblem, phi, last: StageResult, options: SolverOptions, rounds: int = 4):
    """Re-solve the last stage with the threshold of its own solution until the outliers settle."""
    # No scale gauge here: robust losses go with measured points, which fix the scale.
    outliers = target.outliers(phi)
    for _ in range(rounds):
        target = RobustProblem.at(target.problem, target.loss, phi)
        solved = solve(target, phi, last.free, options)
        phi, last = solved.phi, StageResult(last.name, last.free, solved)
        now = target.outliers(phi)
        if all(np.array_equal(a, b) for a, b in zip(now, outliers)):
            break
        outliers = now
    return target, phi, last


def _as_models(measurements) -> tuple[MeasurementModel, ...]:
    models = tuple(measurements) if isinstance(measurements, (list, tuple)) else (measurements,)
    if not models:
        raise DataError("no measurements given")
    return models


