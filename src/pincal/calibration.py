"""Calibrate a robot from measurements: registration, stages, uncertainty.

The flow is one way: robot -> parametrisation -> measurement models ->
problem -> (registration, identifiability, staged solves) -> result.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from pincal.errors import DataError, IdentifiabilityError
from pincal.gauge import ScaleGauge, first_axis_turn
from pincal.identifiability import RANK_TOLERANCE, Identifiability, identify, scale_is_observable
from pincal.measurements import MeasurementModel, PointDistance
from pincal.parametrisation import Parametrisation
from pincal.prior import DEFAULT_PRIOR, Prior
from pincal.problem import CalibrationProblem
from pincal.sessions import bind, campaign_parametrisation, check_campaign
from pincal.start import initial_campaign
from pincal.robust import RobustLoss, RobustProblem
from pincal.result import CalibrationResult, StageResult
from pincal.robot import Robot
from pincal.solver import SolverOptions, solve


@dataclass(frozen=True)
class Stage:
    """One solve of a staged calibration: which parameter kinds are free.

    Attributes:
        name: Shown in reports.
        blocks: Parameter blocks freed (``"base"``, ``"tool"``, ``"plane"``, ``"point"``, ``"joint"``).
        joint_kinds: If given, only these joint parameter kinds are freed.
    """

    name: str
    blocks: frozenset[str]
    joint_kinds: frozenset[str] | None = None

    def candidates(self, param: Parametrisation) -> np.ndarray:
        """(P,) mask of the parameters this stage may free."""
        return np.array(
            [
                p.block in self.blocks and (p.block != "joint" or self.joint_kinds is None or p.kind in self.joint_kinds)
                for p in param.parameters
            ]
        )


BASE_AND_TOOL = Stage("base and tool", frozenset({"base", "tool", "plane", "point"}))
OFFSETS = Stage("encoder offsets", frozenset({"base", "tool", "plane", "point", "joint"}), frozenset({"offset"}))
FULL = Stage("full geometry", frozenset({"base", "tool", "plane", "point", "joint"}))
#: Calibrate the worst-known quantities first, then everything.
DEFAULT_STAGES = (BASE_AND_TOOL, OFFSETS, FULL)


def calibrate(
    robot: Robot,
    measurements: MeasurementModel | Sequence[MeasurementModel],
    stages: tuple[Stage, ...] = DEFAULT_STAGES,
    options: SolverOptions = SolverOptions(),
    rank_tolerance: float = RANK_TOLERANCE,
    prior: Prior | None = DEFAULT_PRIOR,
    robust: RobustLoss | None = None,
    noise_known: bool = False,
    remounted: bool = False,
    known_distances: Sequence[PointDistance] = (),
) -> CalibrationResult:
    """Estimate the robot's geometry, base placement and marker points.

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
        robust: A robust loss (None: least squares). Rows beyond its
            threshold at the solution are reported as outliers.
        noise_known: Take the measurements' stated noise as true for the
            covariance (default: estimate it from the residuals).
        remounted: The markers (and measured frames) were re-mounted between
            sessions: each session gets its own marker points and frames.
        known_distances: Known distances between fixed points (they fix the scale).

    Raises:
        DataError: Too few measurements for the parameters.
        IdentifiabilityError: The data identifies no geometric parameter.
    """
    models = _as_models(measurements)
    check_campaign(models, known_distances)
    param = campaign_parametrisation(robot, models, remounted)
    param, phi = initial_campaign(param, models)
    problem = CalibrationProblem(param, bind(param, models), prior, tuple(known_distances))
    results, identifiability, target, scale_seen = [], None, problem, True
    for stage in stages:
        residual, jacobian = problem.measurement_jacobian(phi)
        candidates = stage.candidates(param)
        gauge = _scale_gauge(param, residual, jacobian, candidates, phi, rank_tolerance)
        turn = first_axis_turn(param, candidates)
        identifiability = identify(jacobian, param, candidates, rank_tolerance, gauge.direction(phi) if gauge else None,
                                   () if turn is None else (turn,))
        _check_redundancy(problem, identifiability, stage)
        target = RobustProblem.at(problem, robust, phi) if robust else problem
        solved = solve(target, phi, identifiability.free, options, gauge)
        results.append(StageResult(stage.name, identifiability.free, solved))
        phi, scale_seen = solved.phi, gauge is None
    if not any(identifiability.free[s].any() for s in param.joint_slices):
        raise IdentifiabilityError("the data identifies no joint parameter: the configurations are too few or too alike")
    if robust:
        target, phi, results[-1] = _settle_outliers(target, phi, results[-1], options)
    result = CalibrationResult.from_solution(target, phi, identifiability, tuple(results), noise_known)
    return replace(result, scale_observable=scale_seen)


def _scale_gauge(param: Parametrisation, residual, jacobian, candidates, phi, tolerance):
    """The overall-scale direction to hold fixed, if the data cannot see it (plane contacts alone)."""
    lengths = np.array([p.block == "joint" and p.unit == "m" for p in param.parameters]) & candidates
    if not lengths.any():
        return None
    direction = param.scale_direction(phi) * candidates
    if scale_is_observable(jacobian[:, candidates], residual, direction[candidates], tolerance):
        return None
    return ScaleGauge.at(param, candidates, phi)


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


def _check_redundancy(problem: CalibrationProblem, identifiability: Identifiability, stage: Stage) -> None:
    n_free, n_residuals = identifiability.n_identifiable, problem.n_residuals
    if n_residuals <= n_free:
        rows = sum(m.n_rows for m in problem.measurements)
        raise DataError(
            f"too few measurements: {rows} rows give {n_residuals} residuals for {n_free} "
            f"identifiable parameters ({stage.name}); measure more configurations"
        )
