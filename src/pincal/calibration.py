"""Calibrate a robot from measurements: registration, stages, uncertainty.

The flow is one way: robot -> parametrisation -> measurement models ->
problem -> (registration, identifiability, staged solves) -> result.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from pincal.errors import DataError, IdentifiabilityError
from pincal.gauge import ScaleGauge
from pincal.identifiability import RANK_TOLERANCE, Identifiability, identify, scale_is_observable
from pincal.measurements import MeasurementModel
from pincal.parametrisation import Parametrisation, parametrise
from pincal.prior import DEFAULT_PRIOR, Prior
from pincal.problem import CalibrationProblem
from pincal.registration import initial_parameters
from pincal.robust import RobustLoss, RobustProblem
from pincal.result import CalibrationResult, StageResult
from pincal.robot import Robot
from pincal.solver import SolverOptions, solve
from pincal.weak_directions import NoiseLevelTest


@dataclass(frozen=True)
class Stage:
    """One solve of a staged calibration: which parameter kinds are free.

    Attributes:
        name: Shown in reports.
        blocks: Parameter blocks freed (``"base"``, ``"tool"``, ``"plane"``, ``"joint"``).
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


BASE_AND_TOOL = Stage("base and tool", frozenset({"base", "tool", "plane"}))
OFFSETS = Stage("encoder offsets", frozenset({"base", "tool", "plane", "joint"}), frozenset({"offset"}))
FULL = Stage("full geometry", frozenset({"base", "tool", "plane", "joint"}))
#: Calibrate the worst-known quantities first, then everything.
DEFAULT_STAGES = (BASE_AND_TOOL, OFFSETS, FULL)


#: How the noise level is taken: estimated from the residuals (the stated noises are then only
#: relative weights), stated (weights as given; the covariance still scaled by the residuals),
#: or known (as given, for the weights and the covariance).
NOISE_MODES = ("estimate", "stated", "known")
#: The last stage is re-solved with the re-estimated noise until it changes by less than this fraction.
NOISE_SETTLED = 0.1
NOISE_ROUNDS = 4


def calibrate(
    robot: Robot,
    measurements: MeasurementModel | Sequence[MeasurementModel],
    stages: tuple[Stage, ...] = DEFAULT_STAGES,
    options: SolverOptions = SolverOptions(),
    rank_tolerance: float = RANK_TOLERANCE,
    prior: Prior | None = DEFAULT_PRIOR,
    robust: RobustLoss | None = None,
    noise: str = "estimate",
) -> CalibrationResult:
    """Estimate the robot's geometry, base placement and marker points.

    Args:
        robot: The robot and its chain (nominal geometry).
        measurements: One measurement model (marker positions, or poses), or
            several (instruments with different noise, plane contacts...).
        stages: Solves in sequence; the first must free only base and tool
            (its result is the nominal model's best fit, ``rms_before``).
        options: Solver stopping rules.
        rank_tolerance: Relative rank tolerance for identifiability.
        prior: Gaussian prior on the joint parameters around nominal (None:
            the data alone). It decides nothing that the data identifies
            well, and keeps weakly identified directions at realistic values.
            Joint parameters that the data pins down less well than the prior
            (:mod:`pincal.weak_directions`) are named as weak and left to it;
            without a prior they are held at nominal (judged against
            :data:`~pincal.prior.DEFAULT_PRIOR`'s tolerances).
        robust: A robust loss (None: least squares). Rows beyond its
            threshold at the solution are reported as outliers.
        noise: ``"estimate"`` (default): the noise level comes from the
            residuals, iterated with the fit, and the models' stated noises
            are relative weights; ``"stated"``: the weights as stated, the
            covariance scaled by the residuals; ``"known"``: as stated for both.

    Raises:
        DataError: Too few measurements for the parameters, or to estimate the noise.
        IdentifiabilityError: The data identifies no geometric parameter.
    """
    if noise not in NOISE_MODES:
        raise ValueError(f"noise must be one of {NOISE_MODES}, not {noise!r}")
    models = _as_models(measurements)
    planes = sorted({name for m in models for name in getattr(m, "plane_names", ())})
    n_markers = max([m.n_markers for m in models if m.tool_kind == "points"], default=0)
    param = parametrise(robot, n_markers, "points", planes, frame=any(m.tool_kind == "pose" for m in models))
    param, phi = initial_parameters(param, models)
    tolerances = (prior or DEFAULT_PRIOR).sigmas(param)
    readings = np.concatenate([m.joint_positions for m in models])
    level = _NoiseLevel(noise, models)
    results, identifiability, target, scale_seen, n_free, held = [], None, None, True, 0, False
    for k, stage in enumerate(stages):
        last = k == len(stages) - 1
        # Re-estimating changes the weights (estimate) or what is held (no prior): else once is enough.
        again = noise == "estimate" or (noise == "stated" and prior is None)
        for round_ in range(NOISE_ROUNDS if last and again else 1):
            changed = level.update(param, phi, n_free) if k > 0 else False
            # Weak parameters are held (no prior) only on a noise level measured with them free:
            # a level taken from an earlier stage's residuals is inflated, and holding on it would keep it so.
            hold = prior is None and last and (round_ > 0 or noise == "known")
            if round_ > 0 and not changed and not (hold and not held and identifiability.weak):
                break
            problem = CalibrationProblem(param, level.models, prior)
            residual, jacobian = problem.measurement_jacobian(phi)
            candidates = stage.candidates(param)
            gauge = _scale_gauge(param, residual, jacobian, candidates, phi, rank_tolerance)
            test = None if k == 0 else NoiseLevelTest(tolerances, readings, level.ratio, hold)
            identifiability = identify(
                jacobian, param, candidates, rank_tolerance, gauge.direction(phi) if gauge else None, test
            )
            _check_redundancy(problem, identifiability, stage)
            if hold:
                phi = _weak_at_nominal(param, phi, identifiability)
            target = RobustProblem.at(problem, robust, phi) if robust else problem
            solved = solve(target, phi, identifiability.free, options, gauge)
            name = stage.name if round_ == 0 else f"{stage.name} (noise re-estimated)"
            results.append(StageResult(name, identifiability.free, solved))
            phi, scale_seen, n_free, held = solved.phi, gauge is None, identifiability.n_identifiable, hold
    if not any(identifiability.identified[s].any() for s in param.joint_slices):
        raise IdentifiabilityError("the data identifies no joint parameter: the configurations are too few or too alike")
    if robust:
        target, phi, results[-1] = _settle_outliers(target, phi, results[-1], options)
    result = CalibrationResult.from_solution(target, phi, identifiability, tuple(results), noise == "known")
    return replace(result, scale_observable=scale_seen, noise_mode=noise)


def _weak_at_nominal(param: Parametrisation, phi: np.ndarray, identifiability: Identifiability) -> np.ndarray:
    """``phi`` with the weak parameters back at nominal (where they are held)."""
    weak = [param.index(w.name) for w in identifiability.weak]
    phi = phi.copy()
    phi[weak] = param.nominal[weak]
    return phi


class _NoiseLevel:
    """The noise level during a calibration: the measurement models as weighted, and the residuals' ratio to it.

    Estimating: each update rescales the models' noise by the residual ratio
    (so the prior weighs against the noise the data really has). Stated:
    the weights stay, the ratio is kept for the noise-level identifiability
    test. Known: the ratio is 1.
    """

    def __init__(self, mode: str, models: tuple) -> None:
        self.mode, self.stated, self.models = mode, models, models
        self.ratio, self.scale = 1.0, 1.0

    def update(self, param: Parametrisation, phi: np.ndarray, n_free: int) -> bool:
        """Re-estimate from the residuals at ``phi`` (``n_free`` parameters fitted); True if it changed materially."""
        if self.mode == "known":
            return False
        residual = np.concatenate([m.compute_error(param, phi) for m in self.models])
        dof = residual.size - n_free
        if dof <= 0:
            raise DataError(
                f"too few measurements to estimate the noise: {residual.size} residuals for {n_free} parameters; "
                "measure more configurations or state the noise"
            )
        ratio = float(np.sqrt(residual @ residual / dof))
        if not np.isfinite(ratio) or ratio <= 0.0:
            return False
        noise = self.scale * ratio
        changed = abs(noise / (self.scale * self.ratio) - 1.0) > NOISE_SETTLED
        if self.mode == "estimate":
            self.scale, self.ratio = noise, 1.0
            self.models = tuple(replace(m, sigma=m.sigma * noise) for m in self.stated)
        else:
            self.ratio = ratio
        return changed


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
    n_free, n_residuals = int(identifiability.free.sum()), problem.n_residuals
    if n_residuals <= n_free:
        rows = sum(m.n_rows for m in problem.measurements)
        raise DataError(
            f"too few measurements: {rows} rows give {n_residuals} residuals for {n_free} "
            f"identifiable parameters ({stage.name}); measure more configurations"
        )
