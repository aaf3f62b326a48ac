"""Exciting trajectories: a finite Fourier series per joint (Swevers et al. 1997), and trajectories from files.

    q_j(t) = c_j + sum_{l=1..H} a_jl / (w l) sin(w l t) - b_jl / (w l) cos(w l t),    w = 2 pi / period

Velocities and accelerations are analytic. With ``sum_l a_jl = 0`` and
``sum_l l b_jl = 0`` both are zero at every multiple of the period, so the
robot starts and stops at rest, and a whole number of periods repeats
exactly (averaging periods lowers noise). Each joint's coefficients are
scaled so that the joint stays within its position limits (less a
margin), its velocity and its acceleration limits at every instant (bounds
from the coefficients, not only at samples), and centred in its range.

:func:`fourier_trajectory` draws the coefficients at random (the
simulator's ``--trajectory random``, the tests, and the random baseline of
the trajectory planner); it checks no torque limit and no self-collision.
``pincal plan --trajectory`` (:mod:`pincal.campaigns.trajectory_design`)
chooses them for the base regressor's condition number, and checks both.
"""

from __future__ import annotations

import math

import numpy as np

from pincal.records import dataclass
from pincal.errors import DataError
from pincal.model.robot import Robot


@dataclass(frozen=True)
class FourierTrajectory:
    """A periodic trajectory per joint.

    Attributes:
        joint_names: The chain joints.
        period: [s].
        centre: (n,) ``c_j`` [rad, m].
        sine, cosine: (n, H) ``a_jl``, ``b_jl`` [rad/s, m/s].
        duration: [s], a whole number of periods.
    """

    joint_names: tuple[str, ...]
    period: float
    centre: np.ndarray
    sine: np.ndarray
    cosine: np.ndarray
    duration: float

    def at(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd) at ``times`` [s], each (N, n)."""
        w = 2 * math.pi / self.period
        orders = np.arange(1, self.sine.shape[1] + 1)
        phase = w * np.outer(np.asarray(times, float), orders)  # (N, H)
        s, c = np.sin(phase), np.cos(phase)
        q = self.centre + (s @ (self.sine / (w * orders)).T) - (c @ (self.cosine / (w * orders)).T)
        qd = c @ self.sine.T + s @ self.cosine.T
        qdd = -(s * w * orders) @ self.sine.T + (c * w * orders) @ self.cosine.T
        return q, qd, qdd

    def derivative_bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(n,) each upper bounds of ``|qd|``, ``|qdd|`` and ``|qddd|`` at every instant, from the coefficients:
        harmonic ``l`` adds ``(w l)^k sqrt(a_jl^2 + b_jl^2)`` to the bound of the k-th derivative of the velocity."""
        w = 2 * math.pi / self.period
        orders = np.arange(1, self.sine.shape[1] + 1)
        size = np.hypot(self.sine, self.cosine)
        return size.sum(axis=1), size @ (w * orders), size @ (w * orders) ** 2

    def extremes(self, samples: int = 2000) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(n,) each: bounds of the lowest and highest position, of ``|qd|`` and of ``|qdd|`` at every instant:
        the extremes over ``samples`` per period widened by the largest slope times half the step."""
        step = self.period / samples
        q, qd, qdd = self.at(np.arange(samples) * step)
        speed, acceleration, jerk = self.derivative_bounds()
        half = step / 2
        return (q.min(axis=0) - speed * half, q.max(axis=0) + speed * half,
                np.abs(qd).max(axis=0) + acceleration * half, np.abs(qdd).max(axis=0) + jerk * half)


@dataclass(frozen=True)
class SampledTrajectory:
    """A trajectory given by samples (a CSV file): a C2 cubic spline through the positions."""

    joint_names: tuple[str, ...]
    times: np.ndarray
    positions: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    def at(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        from scipy.interpolate import CubicSpline

        spline = CubicSpline(self.times - self.times[0], self.positions, axis=0)
        return spline(times), spline(times, 1), spline(times, 2)


@dataclass(frozen=True)
class JointLimits:
    """What a trajectory of the chain stays within, per joint (continuous joints: one turn, [-pi, pi]).

    Attributes:
        lower, upper: (n,) positions, the margin left out at both ends [rad, m].
        velocity: (n,) [rad/s, m/s].
        acceleration: (n,) [rad/s^2, m/s^2].
    """

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


def joint_limits(robot: Robot, margin: float = 0.1, max_velocity=None, max_acceleration=None) -> JointLimits:
    """The chain's limits: its URDF position limits less ``margin`` (a share of each range) at both ends;
    ``max_velocity`` (one value or one per joint; default 80% of the URDF's velocity limit, 2 rad/s without
    one) and ``max_acceleration`` (default three times the velocity limit per second: a URDF gives none)."""
    n = robot.n_joints
    model = robot.chain_model
    lower = np.array([max(j.lower, -math.pi) for j in robot.chain])
    upper = np.array([min(j.upper, math.pi) for j in robot.chain])
    span = upper - lower
    urdf = np.array([float(model.velocityLimit[model.idx_vs[j.index]]) for j in robot.chain])
    velocity = np.where((urdf > 0) & np.isfinite(urdf), 0.8 * urdf, 2.0) if max_velocity is None \
        else np.broadcast_to(np.asarray(max_velocity, float), (n,)).copy()
    acceleration = 3.0 * velocity if max_acceleration is None \
        else np.broadcast_to(np.asarray(max_acceleration, float), (n,)).copy()
    return JointLimits(lower + margin * span, upper - margin * span, velocity, acceleration)


def fitted_trajectory(joint_names: tuple[str, ...], sine: np.ndarray, cosine: np.ndarray, limits: JointLimits,
                      period: float, duration: float, amplitude: np.ndarray | float = 1.0,
                      shift: np.ndarray | float = 0.0) -> FourierTrajectory:
    """The Fourier trajectory of a shape (``sine``, ``cosine``: (n, H), at rest at the period's ends), each joint
    scaled as large as its limits allow, times ``amplitude`` (n,) in (0, 1], and placed in its position range:
    centred (``shift`` 0), or moved by ``shift`` (n,) in [-1, 1] times the room its motion leaves at either end.

    The bounds are rigorous, not sampled: each extreme on a grid of 2000 samples per period, plus the largest
    slope the coefficients allow (:meth:`FourierTrajectory.derivative_bounds`) times half the grid step.
    """
    n = len(joint_names)
    unit = FourierTrajectory(joint_names, period, np.zeros(n), sine, cosine, period)
    low, high, speed, acceleration = unit.extremes()
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.min(np.stack([(limits.upper - limits.lower) / (high - low), limits.velocity / speed,
                                 limits.acceleration / acceleration]), axis=0)
    scale = np.where(np.isfinite(scale), scale, 0.0) * amplitude
    room = np.maximum(limits.upper - limits.lower - scale * (high - low), 0.0) / 2
    centre = (limits.lower + limits.upper) / 2 - scale * (high + low) / 2 + np.clip(shift, -1.0, 1.0) * room
    return FourierTrajectory(joint_names, period, centre, sine * scale[:, None], cosine * scale[:, None], duration)


def rest_shape(sine: np.ndarray, cosine: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The nearest coefficients (n, H) with zero velocity and acceleration at the period's ends:
    ``sum_l a_jl = 0`` and ``sum_l l b_jl = 0`` (projections)."""
    orders = np.arange(1, sine.shape[1] + 1)
    return (sine - sine.mean(axis=1, keepdims=True),
            cosine - np.outer(cosine @ orders, orders) / (orders @ orders))


def fourier_trajectory(robot: Robot, duration: float, rng: np.random.Generator, harmonics: int = 5,
                       period: float | None = None, margin: float = 0.1, max_velocity=None,
                       max_acceleration=None, limits: JointLimits | None = None) -> FourierTrajectory:
    """A random Fourier trajectory inside the chain's limits.

    Args:
        duration: [s]; rounded up to a whole number of periods.
        harmonics: ``H``.
        period: [s] (default: the duration, at most 10 s).
        margin: Share of each joint's range left out at both ends (as :func:`joint_limits` takes it).
        max_velocity: One value or one per joint (default: :func:`joint_limits`').
        max_acceleration: Likewise.
        limits: The limits themselves (instead of the three above).

    Raises:
        DataError: A duration or period that is not positive, or fewer than 2 harmonics.
    """
    period = min(duration, 10.0) if period is None else period
    if period <= 0 or duration <= 0:
        raise DataError("a Fourier trajectory needs a positive duration and period")
    if harmonics < 2:
        raise DataError("a Fourier trajectory at rest at its ends needs at least 2 harmonics (one leaves no motion)")
    periods = max(1, int(math.ceil(duration / period - 1e-9)))
    limits = limits or joint_limits(robot, margin, max_velocity, max_acceleration)
    n = robot.n_joints
    orders = np.arange(1, harmonics + 1)
    sine, cosine = rest_shape(rng.normal(size=(n, harmonics)) / orders, rng.normal(size=(n, harmonics)) / orders)
    return fitted_trajectory(robot.joint_names, sine, cosine, limits, period, periods * period)


def sampled_trajectory(recording) -> SampledTrajectory:
    """The trajectory of a recording or trajectory file (its clock and positions)."""
    return SampledTrajectory(recording.joint_names, recording.times, recording.positions)


def trajectory_csv(trajectory, rate: float) -> bytes:
    """The trajectory sampled at ``rate`` [Hz] from time 0 to its duration, in the recording format: ``time``,
    positions, ``.velocity`` and ``.effort`` columns, every effort cell empty (nothing measured yet: ready to be
    sent to a controller, or to ``pincal simulate --dynamics --trajectory``)."""
    count = int(math.floor(trajectory.duration * rate + 1e-9)) + 1
    times = np.arange(count) / rate
    q, qd, _ = trajectory.at(times)
    names = trajectory.joint_names
    lines = [",".join(["time", *names, *(f"{j}.velocity" for j in names), *(f"{j}.effort" for j in names)])]
    empty = "," * (len(names) - 1)
    for k in range(count):
        cells = [repr(float(times[k])), *(repr(float(v)) for v in q[k]), *(repr(float(v)) for v in qd[k])]
        lines.append(",".join(cells) + "," + empty)
    return ("\n".join(lines) + "\n").encode()
