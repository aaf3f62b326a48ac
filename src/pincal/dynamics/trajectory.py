"""Exciting trajectories: a finite Fourier series per joint (Swevers et al. 1997), and trajectories from files.

    q_j(t) = c_j + sum_{l=1..H} a_jl / (w l) sin(w l t) - b_jl / (w l) cos(w l t),    w = 2 pi / period

Velocities and accelerations are analytic. With ``sum_l a_jl = 0`` and
``sum_l l b_jl = 0`` both are zero at every multiple of the period, so the
robot starts and stops at rest, and a whole number of periods repeats
exactly (averaging periods lowers noise). Each joint's coefficients are
drawn at random and scaled so that the joint stays within its position
limits (less a margin), its velocity and its acceleration limits.

This is the simple generator the tests and the simulator use until the
trajectory optimiser (``pincal plan --trajectory``) chooses coefficients
for the regressor's condition number; it checks no self-collision.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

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


def fourier_trajectory(robot: Robot, duration: float, rng: np.random.Generator, harmonics: int = 5,
                       period: float | None = None, margin: float = 0.1, max_velocity: float | None = None,
                       max_acceleration: float | None = None) -> FourierTrajectory:
    """A random Fourier trajectory inside the chain's limits.

    Args:
        duration: [s]; rounded up to a whole number of periods.
        harmonics: ``H``.
        period: [s] (default: the duration, at most 10 s).
        margin: Share of each joint's range left free at both ends.
        max_velocity: [rad/s, m/s] per joint (default: 80% of the URDF's velocity limit, 2 rad/s without one).
        max_acceleration: [rad/s^2, m/s^2] (default: three times the velocity limit per second).

    Raises:
        DataError: A duration or period that is not positive, or fewer than 2 harmonics.
    """
    period = min(duration, 10.0) if period is None else period
    if period <= 0 or duration <= 0:
        raise DataError("a Fourier trajectory needs a positive duration and period")
    if harmonics < 2:
        raise DataError("a Fourier trajectory at rest at its ends needs at least 2 harmonics (one leaves no motion)")
    periods = max(1, int(math.ceil(duration / period - 1e-9)))
    n = robot.n_joints
    model = robot.chain_model
    lower = np.array([max(j.lower, -math.pi) for j in robot.chain])
    upper = np.array([min(j.upper, math.pi) for j in robot.chain])
    span = upper - lower
    centre = (lower + upper) / 2
    half = (0.5 - margin) * span
    limits = np.array([float(model.velocityLimit[model.idx_vs[j.index]]) for j in robot.chain])
    velocity = np.where((limits > 0) & np.isfinite(limits), 0.8 * limits, 2.0) if max_velocity is None \
        else np.full(n, max_velocity)
    acceleration = 3.0 * velocity if max_acceleration is None else np.full(n, max_acceleration)
    orders = np.arange(1, harmonics + 1)
    sine = rng.normal(size=(n, harmonics)) / orders
    cosine = rng.normal(size=(n, harmonics)) / orders
    sine -= sine.mean(axis=1, keepdims=True)  # zero velocity at the period's ends
    cosine -= np.outer(cosine @ orders, orders) / (orders @ orders)  # zero acceleration there
    probe = FourierTrajectory(robot.joint_names, period, np.zeros(n), sine, cosine, period)
    q, qd, qdd = probe.at(np.linspace(0.0, period, 2000))
    scale = np.min(np.stack([half / np.abs(q).max(axis=0), velocity / np.abs(qd).max(axis=0),
                             acceleration / np.abs(qdd).max(axis=0)]), axis=0)
    return FourierTrajectory(robot.joint_names, period, centre, sine * scale[:, None], cosine * scale[:, None],
                             periods * period)


def sampled_trajectory(recording) -> SampledTrajectory:
    """The trajectory of a recording or trajectory file (its clock and positions)."""
    return SampledTrajectory(recording.joint_names, recording.times, recording.positions)


def trajectory_csv(trajectory, rate: float) -> bytes:
    """The trajectory sampled at ``rate`` [Hz] in the recording format (``time``, positions, ``.velocity``;
    no effort columns: ready to be sent to a controller, or to ``pincal simulate --dynamics``)."""
    count = int(math.floor(trajectory.duration * rate + 1e-9)) + 1
    times = np.arange(count) / rate
    q, qd, _ = trajectory.at(times)
    names = trajectory.joint_names
    lines = [",".join(["time", *names, *(f"{j}.velocity" for j in names)])]
    for k in range(count):
        lines.append(",".join([repr(float(times[k])), *(repr(float(v)) for v in q[k]), *(repr(float(v)) for v in qd[k])]))
    return ("\n".join(lines) + "\n").encode()
