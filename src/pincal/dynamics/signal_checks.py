"""What is wrong with a recording's signals, named rather than assumed away.

- clock gaps (the recording is cut there) and jitter (resampled), or no clock at all (a stated rate);
- a torque channel that is mostly exactly zero (a quantised or dead signal): neither fitted nor scored;
- a torque channel quantised coarsely against its spread (noted; still used);
- a recorded velocity channel that lags the positions' derivative (it is never used: positions are
  differentiated), or does not follow it;
- a joint that hardly moves (its friction, offset and rotor inertia cannot be identified).
"""

from __future__ import annotations

import numpy as np

from pincal.records import dataclass
from pincal.dynamics.recording import TorqueRecording
from pincal.dynamics.signals import Processed

#: A torque channel exactly zero on more than this share of its samples is not used.
MOSTLY_ZERO = 0.5
#: A quantum above this share of a channel's spread (standard deviation) is named.
COARSE_QUANTUM = 0.01
#: A joint whose position spans less than this [rad, m] hardly moves.
STILL_RANGE = 0.02


@dataclass(frozen=True)
class SignalCheck:
    """One finding: its kind, the joint it concerns (or None), and a sentence for the user."""

    kind: str
    joint: str | None
    text: str


@dataclass(frozen=True)
class SignalChecks:
    """The findings on one recording, and the torque channels that cannot be used.

    Attributes:
        checks: Every finding, in the order gaps, clock, filter, channels, velocities, joints.
        unusable: (n,) True for joints whose torque is neither fitted nor scored (absent, mostly zero).
    """

    checks: tuple[SignalCheck, ...]
    unusable: np.ndarray

    def texts(self) -> list[str]:
        return [c.text for c in self.checks]


def check_signals(recording: TorqueRecording, processed: Processed,
                  prismatic: tuple[bool, ...] | None = None) -> SignalChecks:
    """The findings on ``recording`` after its signal stage ``processed`` (``prismatic``: per joint, for units)."""
    names = recording.joint_names
    checks = _clock(recording, processed)
    unusable = ~recording.measured_joints
    for k, name in enumerate(names):
        channel = recording.torques[:, k]
        if unusable[k]:
            continue
        zero = float(np.mean(channel == 0.0))
        if zero > MOSTLY_ZERO:
            unusable[k] = True
            checks.append(SignalCheck("mostly-zero", name, f"{name}: its torque is exactly zero on {100 * zero:.0f}% "
                                      "of the samples (a quantised or dead channel): not fitted, not scored"))
            continue
        quantum = _quantum(channel)
        spread = float(np.std(channel))
        if quantum > COARSE_QUANTUM * spread > 0:
            checks.append(SignalCheck("quantised", name, f"{name}: its torque is quantised in steps of {quantum:.3g} "
                                      f"({100 * quantum / spread:.1f}% of its spread)"))
    checks += _velocity_lag(recording, processed)
    grid = processed.grid
    for k, name in enumerate(names):
        span = float(np.ptp(grid.q[:, k]))
        if span < STILL_RANGE:
            unit = "m" if prismatic is not None and prismatic[k] else "rad"
            checks.append(SignalCheck("still-joint", name, f"{name} hardly moves ({span:.3g} {unit}): its friction, "
                                      "offset and rotor inertia cannot be told apart"))
    return SignalChecks(tuple(checks), unusable)


def _clock(recording: TorqueRecording, processed: Processed) -> list[SignalCheck]:
    checks = []
    shortest, median, longest = processed.steps
    pieces = processed.pieces
    for (_, end), (start, _) in zip(pieces[:-1], pieces[1:]):
        checks.append(SignalCheck("gap", None, f"clock gap of {start - end:.3g} s at t = {end:.6g} s: the recording "
                                  "is cut there and each piece filtered on its own"))
    if recording.clock == "stated rate":
        checks.append(SignalCheck("stated-rate", None, f"no clock in the file: the stated {processed.rate:g} Hz sets "
                                  "the time scale (velocities scale with it, accelerations with its square: a wrong "
                                  "rate shows as wrong inertia and friction)"))
    elif processed.resampled:
        checks.append(SignalCheck("jitter", None, f"clock steps {1e3 * shortest:.3g} to {1e3 * longest:.3g} ms "
                                  f"(median {1e3 * median:.3g} ms): resampled onto a uniform {processed.rate:.4g} Hz "
                                  "grid"))
    return checks


def _quantum(channel: np.ndarray) -> float:
    """The typical step between the distinct values of a channel (its quantisation), 0 for a constant."""
    values = np.unique(channel)
    if values.size < 2:
        return 0.0
    return float(np.median(np.diff(values)))


def _velocity_lag(recording: TorqueRecording, processed: Processed) -> list[SignalCheck]:
    """Whether the recorded velocities follow the positions' derivative, and their lag."""
    if recording.velocities is None:
        return []
    from scipy.signal import correlate, correlation_lags

    grid = processed.grid
    lags, poor = [], []
    step = 1.0 / processed.rate
    reach = int(min(len(grid.times) // 4, processed.rate))  # lags up to a second
    for k, name in enumerate(recording.joint_names):
        derivative = grid.qd[:, k]
        if np.std(derivative) < 1e-3:
            continue
        recorded = np.interp(grid.times, recording.times, recording.velocities[:, k])
        a, b = derivative - derivative.mean(), recorded - recorded.mean()
        correlation = correlate(b, a, mode="full", method="fft")
        shifts = correlation_lags(len(b), len(a), mode="full")
        window = np.abs(shifts) <= reach
        best = int(np.argmax(correlation[window]))
        peak = correlation[window][best] / (np.linalg.norm(a) * np.linalg.norm(b) + 1e-300)
        if peak < 0.5:
            poor.append(name)
        else:
            lags.append(shifts[window][best] * step)
    checks = []
    if lags and abs(np.median(lags)) > 1.5 * step:
        checks.append(SignalCheck("velocity-lag", None, f"the recorded velocities lag the positions' derivative by "
                                  f"{np.median(lags):.3g} s (a filtered estimate): not used, the positions are "
                                  "differentiated"))
    for name in poor:
        checks.append(SignalCheck("velocity-mismatch", name, f"{name}: the recorded velocity does not follow the "
                                  "positions' derivative (correlation below 0.5): not used"))
    return checks
