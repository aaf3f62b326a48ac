"""Exciting trajectories designed before the robot moves: ``pincal plan --trajectory``.

What dynamic identification can determine is decided by the trajectory: the
base regressor's condition number (:mod:`pincal.campaigns.excitation`). The
design, within a time limit:

1. **Random baseline.** Random Fourier trajectories of the same duration,
   period and harmonics, scaled into the position, velocity and acceleration
   limits (:func:`pincal.dynamics.trajectory.fourier_trajectory`) and placed
   at random in the room that leaves in each joint's range, each
   checked against every limit along its whole path
   (:class:`pincal.campaigns.trajectory_limits.TrajectoryLimits`): the
   feasible ones are what a plan is compared with, and the best of them are
   the starts.
2. **Local optimisation** from each start in turn (L-BFGS-B, finite-difference
   gradients) of the criterion on one period (``24 H`` samples, at least
   100), over variables that keep the joints inside their position,
   velocity and acceleration limits whatever their values, with smooth
   penalties for the torque limit, the workspace and the checked pairs'
   bounding capsules (a cheap, smooth stand-in for self-collision). Of the
   improving points of a run, the best one that passes every check along
   the whole path is kept (the exact check is too slow for every point, and
   not smooth).
3. **Result.** The best feasible trajectory (a random one if no optimised
   point beats it), its criterion on the samples to be written, and the
   baseline's.

A run ends when its criterion stops gaining (2% over 20 evaluations per variable) or at the time limit,
which keeps time for the last checks; the next start then begins, until the starts or the time run out.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from scipy.optimize import minimize

from pincal.records import dataclass
from pincal.campaigns.excitation import Excitation, Figures, ShapeSpace
from pincal.campaigns.trajectory_limits import TrajectoryLimits, Violation
from pincal.dynamics.regressor import TorqueRegressor
from pincal.dynamics.structure import structural_base_parameters
from pincal.dynamics.trajectory import FourierTrajectory, fitted_trajectory, fourier_trajectory
from pincal.errors import PincalError
from pincal.model.path_collision import SAMPLING_MARGIN

#: Share of the effort limit the optimiser's penalty starts at (its samples are sparser than the check's).
TORQUE_PENALTY_START = 0.97
#: Weight of the squared penalties against the criterion (a log).
PENALTY_WEIGHT = 10.0
#: Points whose penalty is below this are worth the exact check (the penalties' thresholds keep a margin).
PENALTY_TOLERANCE = 0.05
#: Share of the time left the random baseline may take (once it has one trajectory).
BASELINE_SHARE = 0.3
#: A run stops when its criterion has not gained this much (a log: 2%) in this many evaluations per variable.
STALL_GAIN = 0.02
STALL_EVALUATIONS_PER_VARIABLE = 20
#: Checks along the whole path kept time for at the end (the bisection over a run's points; cut short there).
CHECKS_RESERVED = 3
#: Amplitudes tried when no random trajectory at full amplitude meets the limits.
SMALLER_AMPLITUDES = (0.5, 0.2, 0.05)


@dataclass(frozen=True)
class Baseline:
    """Random feasible Fourier trajectories of the same duration, period and harmonics.

    Attributes:
        figures: Their figures, on the samples the plan is written at (one period).
        trajectories: The trajectories.
        drawn: How many were drawn to find them.
        rejected: (limit, count) of the draws that broke a limit, most frequent first.
        amplitude: Share of the largest amplitude they were drawn at (1 unless no full one met the limits).
    """

    figures: tuple[Figures, ...]
    trajectories: tuple[FourierTrajectory, ...]
    drawn: int
    rejected: tuple[tuple[str, int], ...]
    amplitude: float

    def median(self, criterion: str) -> float:
        """The median condition number, or log-determinant."""
        values = [f.condition_number if criterion == "cond" else f.log_determinant for f in self.figures]
        return float(np.median(values))


@dataclass(frozen=True)
class TrajectoryPlan:
    """A designed trajectory and what it promises.

    Attributes:
        trajectory: The trajectory.
        criterion: ``cond`` or ``logdet``.
        figures: Its figures on the samples written (``rate``), over one period.
        baseline: The random feasible trajectories it is compared with.
        start: The figures of the random trajectory its optimisation started from.
        optimised: Whether an optimised point beat the best random one.
        starts: Local optimisations run.
        evaluations: Criterion evaluations.
        elapsed: Time the design took [s].
        stopped: ``"converged"`` (every start ran to its end) or ``"time limit"``.
        n_base: Structural base parameters.
        rate: Sample rate of the written trajectory [Hz].
    """

    trajectory: FourierTrajectory
    criterion: str
    figures: Figures
    baseline: Baseline
    start: Figures
    optimised: bool
    starts: int
    evaluations: int
    elapsed: float
    stopped: str
    n_base: int
    rate: float


class _OutOfTime(Exception):
    pass


class _Stalled(Exception):
    pass


def design_trajectory(limits: TrajectoryLimits, duration: float, period: float, harmonics: int, rate: float,
                      criterion: str = "cond", time_limit: float = 60.0, random_count: int = 20, starts: int = 3,
                      seed: int = 0, progress: Callable[[str], None] | None = None,
                      started: float | None = None, max_evaluations: int | None = None) -> TrajectoryPlan:
    """Design an exciting trajectory (see the module's docstring).

    Args:
        limits: Every limit, the robot's chain with them.
        duration: [s], a whole number of periods.
        period: [s].
        harmonics: ``H``, at least 2.
        rate: Sample rate of the trajectory to be written [Hz] (its samples are where the figures are taken).
        criterion: ``cond`` (minimise the condition number) or ``logdet`` (maximise the log-determinant).
        time_limit: The design ends within it [s], from ``started``.
        random_count: Random feasible trajectories to compare with (and to start from).
        starts: Local optimisations, from the best random trajectories.
        seed: Seed of the random trajectories.
        progress: Called with a line of text at each step.
        started: ``time.monotonic()`` when the command began (default: now).
        max_evaluations: Criterion evaluations each local optimisation may take (default: until it stops
            gaining): with a time limit it cannot reach, the result no longer depends on the machine's speed.

    Raises:
        PincalError: An infeasible request: no trajectory meets the limits (naming the limit), or none
            identifies the base parameters (a period too short for the harmonics, limits too tight).
    """
    say = progress or (lambda text: None)
    started = time.monotonic() if started is None else started
    deadline = started + time_limit
    robot = limits.robot
    regressor = TorqueRegressor(robot)
    base = structural_base_parameters(regressor)
    excitation = Excitation(regressor, base)
    written = _one_period(period, rate)
    space = ShapeSpace(robot.joint_names, harmonics, period, duration, limits.joints)
    say(f"{base.n_base} base parameters; drawing {random_count} random feasible trajectories")
    now = time.monotonic()
    baseline, check = _baseline(limits, space, excitation, written, random_count, seed,
                                now + BASELINE_SHARE * (deadline - now), deadline, say)
    # kept for the end: a few checks of a run's best points, and the figures of the result
    reserve = CHECKS_RESERVED * check + 0.5
    order = np.argsort([f.objective(criterion) for f in baseline.figures])
    best_trajectory, best = baseline.trajectories[order[0]], baseline.figures[order[0]]
    start_figures, optimised, evaluations, runs, stopped = best, False, 0, 0, "converged"
    grid = np.arange(max(100, 24 * harmonics)) * (period / max(100, 24 * harmonics))
    dense = np.arange(2 * len(grid)) * (period / (2 * len(grid)))
    for index in order[:starts]:
        if time.monotonic() >= deadline - reserve:
            stopped = "time limit"
            break
        runs += 1
        say(f"optimising from random trajectory {index + 1} (condition number "
            f"{baseline.figures[index].condition_number:.4g}), start {runs} of at most {starts}")
        x0 = space.variables(baseline.trajectories[index])
        run = _LocalRun(limits, space, excitation, criterion, grid, dense, deadline - reserve, space.trajectory(x0),
                        max_evaluations)
        out_of_time = run.optimise(x0)
        evaluations += run.evaluations
        stopped = "time limit" if out_of_time else stopped
        found = run.best_feasible(deadline - 0.5)
        if found is None:
            say("no optimised point passed every check along the whole path: the start is kept")
            continue
        figures = excitation.figures(found, written)
        say(f"start {runs}: condition number {figures.condition_number:.4g} after {run.evaluations} evaluations")
        if figures.objective(criterion) < best.objective(criterion):
            best_trajectory, best, optimised, start_figures = found, figures, True, baseline.figures[index]
    if not np.isfinite(best.condition_number) or best.condition_number > 1e8:
        raise PincalError(f"no trajectory within the limits identifies the {base.n_base} base parameters: the best "
                          f"found leaves the base regressor's condition number at {best.condition_number:.3g} "
                          f"({harmonics} harmonics of a {period:g} s period: a longer --period, more --harmonics or "
                          "wider velocity and acceleration limits excite more)")
    return TrajectoryPlan(best_trajectory, criterion, best, baseline, start_figures, optimised, runs, evaluations,
                          time.monotonic() - started, stopped, base.n_base, rate)


def random_baseline(limits: TrajectoryLimits, duration: float, period: float, harmonics: int, rate: float,
                    count: int, seed: int = 0, time_limit: float = 600.0) -> Baseline:
    """``count`` random feasible Fourier trajectories as the design draws them (for comparisons: a benchmark's
    50), with their figures on the samples at ``rate``; within ``time_limit`` [s] (fewer if it ends first)."""
    regressor = TorqueRegressor(limits.robot)
    excitation = Excitation(regressor, structural_base_parameters(regressor))
    written = _one_period(period, rate)
    space = ShapeSpace(limits.robot.joint_names, harmonics, period, duration, limits.joints)
    deadline = time.monotonic() + time_limit
    return _baseline(limits, space, excitation, written, count, seed, deadline, deadline, lambda text: None)[0]


def _one_period(period: float, rate: float) -> np.ndarray:
    """The samples of one period at ``rate`` [Hz] (the trajectory repeats: the criterion of the whole is that of
    one period where the period holds a whole number of samples, and nearly so otherwise)."""
    return np.arange(max(2, int(np.ceil(period * rate - 1e-9)))) / rate


def _baseline(limits: TrajectoryLimits, space: ShapeSpace, excitation: Excitation, written: np.ndarray,
              count: int, seed: int, until: float, deadline: float, say) -> tuple[Baseline, float]:
    """Random feasible trajectories (drawn at full amplitude, else at smaller ones), and the longest time a
    feasible one's check took [s]; infeasible requests refused."""
    rng = np.random.default_rng(seed)
    robot = limits.robot
    drawn, rejected, longest = 0, {}, 0.0
    violations: list[Violation] = []
    for amplitude in (1.0, *SMALLER_AMPLITUDES):
        found, figures = [], []
        attempts = max(20 * count, 200) if amplitude == 1.0 else max(2 * count, 40)
        for attempt in range(attempts):
            if not found and attempt >= max(5 * count, 50):  # none of many: try smaller motions
                break
            shape = fourier_trajectory(robot, space.duration, rng, space.harmonics, space.period, limits=space.limits)
            # anywhere in the joints' ranges: the room the motion leaves is shared at random between its ends
            trajectory = fitted_trajectory(robot.joint_names, shape.sine, shape.cosine, space.limits, space.period,
                                           space.duration, amplitude, rng.uniform(-1.0, 1.0, robot.n_joints))
            drawn += 1
            checking = time.monotonic()
            violation = limits.violation(trajectory)
            if violation is not None:
                rejected[violation.limit] = rejected.get(violation.limit, 0) + 1
                violations.append(violation)
            else:
                longest = max(longest, time.monotonic() - checking)
                found.append(trajectory)
                figures.append(excitation.figures(trajectory, written))
            if len(found) >= count or (found and time.monotonic() > until):
                break
            if time.monotonic() > deadline:
                raise PincalError(_infeasible(violations, rejected, drawn, within_time=True))
        if found:
            say(f"random baseline: {len(found)} feasible of {drawn} drawn")
            counts = tuple(sorted(rejected.items(), key=lambda item: -item[1]))
            return Baseline(tuple(figures), tuple(found), drawn, counts, amplitude), longest
    raise PincalError(_infeasible(violations, rejected, drawn))


def _infeasible(violations: list[Violation], rejected: dict[str, int], drawn: int, within_time: bool = False) -> str:
    """The refusal of limits no trajectory meets: the limit that the smallest motions tried still break."""
    last = violations[-max(1, len(violations) // 4):]  # the smallest amplitudes tried
    kinds = [v.limit for v in last]
    kind = max(set(kinds), key=kinds.count)
    example = next(v for v in reversed(last) if v.limit == kind)
    if within_time:
        return (f"no random trajectory met every limit within the --time-limit ({drawn} drawn; most broke the "
                f"{kind} limit: {example.text})")
    return (f"no trajectory meets the {kind} limit: of {drawn} random trajectories, down to "
            f"{SMALLER_AMPLITUDES[-1]:.0%} of the largest amplitude the position, velocity and acceleration limits "
            f"allow, none does ({example.text})")


class _LocalRun:
    """One local optimisation: its objective, its improving points, and the best feasible of them.

    The penalties, on a grid twice the criterion's: each joint's torque beyond 97% of its effort limit;
    each workspace point beyond the floor or box with 3 cm to spare; each checked pair's bounding capsules
    (:mod:`pincal.model.capsules`) closer than the clearance plus the sampling margin plus 1 cm, or than 5 mm
    closer than they come at the start where that is closer (capsules that always overlap, around links that
    pass close).
    """

    def __init__(self, limits: TrajectoryLimits, space: ShapeSpace, excitation: Excitation, criterion: str,
                 grid: np.ndarray, dense: np.ndarray, deadline: float, start: FourierTrajectory,
                 max_evaluations: int | None = None) -> None:
        self.limits, self.space, self.excitation, self.criterion = limits, space, excitation, criterion
        self.grid, self.dense, self.deadline = grid, dense, deadline
        self.budget = max_evaluations
        self.evaluations, self.last_gain, self.gained = 0, 0, np.inf
        self.improving: list[tuple[float, np.ndarray]] = []  # nearly penalty-free points, each better
        q, qd, qdd = start.at(dense)
        self.torque_limit = limits.effort.copy()
        if limits.limited_torque.any():
            at_start = np.abs(limits.torques(q, qd, qdd)).max(axis=0)
            self.torque_limit = np.minimum(limits.effort, np.maximum(TORQUE_PENALTY_START * limits.effort, at_start))
        self.keep = None
        if limits.collision is not None:
            wanted = limits.collision.clearance + SAMPLING_MARGIN + 0.01
            self.keep = np.minimum(wanted, limits.collision.capsules.pair_distances(q).min(axis=0) - 0.005)

    def objective(self, x: np.ndarray) -> float:
        if time.monotonic() > self.deadline:
            raise _OutOfTime
        if self.evaluations - self.last_gain > STALL_EVALUATIONS_PER_VARIABLE * len(x):
            raise _Stalled
        if self.budget is not None and self.evaluations >= self.budget:
            raise _Stalled
        self.evaluations += 1
        trajectory = self.space.trajectory(x)
        value = self.excitation.figures(trajectory, self.grid, fast=True).objective(self.criterion)
        penalty = self.penalty(trajectory)
        total = value + penalty
        if not np.isfinite(total):
            return 1e6
        if penalty <= PENALTY_TOLERANCE and (not self.improving or value < self.improving[-1][0]):
            if not self.improving or value < self.gained - STALL_GAIN:
                self.last_gain, self.gained = self.evaluations, value
            self.improving.append((value, np.array(x, copy=True)))
        return total

    def penalty(self, trajectory: FourierTrajectory) -> float:
        limits = self.limits
        q, qd, qdd = trajectory.at(self.dense)
        total = 0.0
        if limits.limited_torque.any():
            ratio = np.abs(limits.torques(q, qd, qdd)) / self.torque_limit
            total += float(np.sum(np.maximum(ratio - 1.0, 0.0) ** 2))
        if limits.workspace.floor is not None or limits.workspace.box_min is not None:
            excess = limits.workspace_excess(limits.points(q), 0.03) / 0.01  # [cm] beyond, with 3 cm to spare
            total += float(np.sum(np.maximum(excess, 0.0) ** 2))
        if self.keep is not None:
            short = (self.keep - limits.collision.capsules.pair_distances(q)) / 0.01  # [cm] closer than kept
            total += float(np.sum(np.maximum(short, 0.0) ** 2))
        return PENALTY_WEIGHT * total

    def optimise(self, x0: np.ndarray) -> bool:
        """Run from ``x0``; True if the time limit stopped it."""
        try:
            minimize(self.objective, x0, method="L-BFGS-B", options={"maxiter": 1000, "ftol": 1e-9})
        except _Stalled:
            return False
        except _OutOfTime:
            return True
        return False

    def best_feasible(self, deadline: float) -> FourierTrajectory | None:
        """The best improving point that passes every check (a bisection over them: feasibility mostly
        holds up to some point of the run and fails after it), or None; cut short at ``deadline``."""
        points = self.improving
        low, high, found = 0, len(points) - 1, None
        if not points:
            return None
        last = self.space.trajectory(points[-1][1])
        if self.limits.violation(last) is None:
            return last
        while low < high and time.monotonic() < deadline:  # points[high] fails; find the last that passes
            middle = (low + high) // 2
            trajectory = self.space.trajectory(points[middle][1])
            violation = self.limits.violation(trajectory)
            if violation is None:
                found, low = trajectory, middle + 1
            else:
                high = middle
        return found
