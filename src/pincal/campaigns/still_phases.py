"""From a robot's recording (joint readings and measurements over time) to measurement rows.

A calibration campaign recorded as a time series (a ROS bag, say) moves the
robot from configuration to configuration and holds it still at each while
the instrument measures. This module finds those still phases in the joint
readings, averages the joints and every measurement there, and says what it
dropped and why. It knows nothing of bags: :mod:`pincal.io.bags` reads them
into a :class:`Recording`.

Times are seconds from the recording's start. A joint is *still* at a
sample when its speed over a window of ``window`` seconds (a central
difference of the interpolated readings) is below ``speed``; a still
phase is a stretch where every joint is still, at least ``min_duration``
long, with no gap in the readings longer than ``max_gap``. Its first and
last ``settle`` seconds are left out (the arm rings after stopping).

Time matching: a measurement sample stamped ``t`` counts for a phase when
the joints were still throughout ``[t - tolerance, t + tolerance]``, i.e.
its stamp lies inside the trimmed phase shrunk by ``tolerance`` at both
ends, so that an offset of up to ``tolerance`` between the joint and the
instrument clocks cannot pair a measurement with a moving arm.
"""

from __future__ import annotations

import numpy as np

from pincal.records import dataclass
from pincal.errors import DataError
from pincal.io.recordings import JointSamples, Recording


@dataclass(frozen=True)
class StillSettings:
    """How still phases are found and matched (see the module docstring).

    Attributes:
        speed: A joint is still below this speed [rad/s] or [m/s].
        window: Time over which speeds are taken [s].
        min_duration: Shortest still phase kept [s].
        settle: Left out at both ends of a still phase [s].
        tolerance: Largest offset between joint and measurement time stamps [s].
        max_gap: Longest gap in the joint readings inside a still phase [s].
        max_spread: A measurement whose samples spread more than this around
            their mean in a phase [m] was moving: the phase is dropped.
        max_rotation_spread: The same for orientations [rad].
    """

    speed: float = 0.005
    window: float = 0.1
    min_duration: float = 0.5
    settle: float = 0.1
    tolerance: float = 0.02
    max_gap: float = 0.25
    max_spread: float = 1e-3
    max_rotation_spread: float = 0.01

    def __post_init__(self) -> None:
        for name in ("speed", "window", "min_duration", "max_gap", "max_spread", "max_rotation_spread"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise DataError(f"still-phase setting {name} must be a positive number, not {value}")
        for name in ("settle", "tolerance"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise DataError(f"still-phase setting {name} must be zero or positive, not {value}")


@dataclass(frozen=True)
class Phase:
    """A still phase that became a row.

    Attributes:
        start, end: The phase after trimming ``settle`` [s].
        joint_samples: Joint readings averaged (the fewest of any joint).
        measurement_samples: Samples averaged per measurement (0: not seen).
        spread: Largest distance of a measurement sample from its mean [m].
    """

    start: float
    end: float
    joint_samples: int
    measurement_samples: tuple[int, ...]
    spread: float

    @property
    def time(self) -> float:
        """Middle of the phase [s]."""
        return 0.5 * (self.start + self.end)


@dataclass(frozen=True)
class Dropped:
    """A still phase that did not become a row, and why."""

    start: float
    end: float
    reason: str


@dataclass(frozen=True)
class StillRows:
    """Measurement rows made from a recording's still phases.

    Attributes:
        joint_names: Every recorded joint, in recording order.
        joint_positions: (N, n) averaged readings.
        points: (N, K, 3) averaged positions in the measurement frame [m], NaN where not seen.
        orientations: (N, 1, 4) averaged quaternions (x, y, z, w, w >= 0) of a
            measured frame, or None for points.
        phases: What each row was averaged from.
        dropped: Still phases left out, with the reason.
        frame: The measurement frame.
    """

    joint_names: tuple[str, ...]
    joint_positions: np.ndarray
    points: np.ndarray
    orientations: np.ndarray | None
    phases: tuple[Phase, ...]
    dropped: tuple[Dropped, ...]
    frame: str

    @property
    def n_rows(self) -> int:
        return len(self.phases)


def still_rows(recording: Recording, settings: StillSettings = StillSettings()) -> StillRows:
    """One measurement row per still phase of ``recording``.

    Raises:
        DataError: No joints or measurements, measurements in several frames,
            or a pose mixed with other measurements.
    """
    _check(recording)
    intervals, dropped = _still_intervals(recording.joints, settings)
    phases, joints, points, orientations = [], [], [], []
    measured = recording.measured
    for start, end in intervals:
        row = _phase_row(recording, start, end, settings)
        if isinstance(row, Dropped):
            dropped.append(row)
            continue
        phase, q, p, o = row
        phases.append(phase)
        joints.append(q)
        points.append(p)
        orientations.append(o)
    n = len(phases)
    return StillRows(
        joint_names=recording.joint_names,
        joint_positions=np.array(joints).reshape(n, len(recording.joints)),
        points=np.array(points).reshape(n, len(measured), 3),
        orientations=np.array(orientations).reshape(n, 1, 4) if measured[0].is_pose else None,
        phases=tuple(phases),
        dropped=tuple(sorted(dropped, key=lambda d: d.start)),
        frame=measured[0].frame,
    )


def _check(recording: Recording) -> None:
    if not recording.joints:
        raise DataError(f"{recording.source}: no joint readings")
    if not recording.measured:
        raise DataError(f"{recording.source}: no measurements")
    empty = [m.source for m in recording.measured if m.times.size == 0]
    if empty:
        raise DataError(f"{recording.source}: no samples of {', '.join(empty)}")
    if any(m.is_pose for m in recording.measured) and len(recording.measured) > 1:
        raise DataError(f"{recording.source}: a measured frame (pose) cannot be combined with other measurements")
    frames = sorted({m.frame for m in recording.measured})
    if len(frames) > 1:
        raise DataError(
            f"{recording.source}: measurements in several frames ({', '.join(frames)}): calibration needs one "
            "measurement frame"
        )


# ----------------------------------------------------------------------------- still phases


def _still_intervals(joints, settings: StillSettings) -> tuple[list[tuple[float, float]], list[Dropped]]:
    """Stretches where every joint is still, long enough, and the short ones as dropped."""
    common = None
    for joint in joints:
        runs = _joint_still_runs(joint, settings)
        common = runs if common is None else _intersect(common, runs)
    kept, dropped = [], []
    for start, end in common:
        if end - start >= settings.min_duration:
            kept.append((start, end))
        elif end - start >= settings.window:  # a mere turning point is no phase worth naming
            dropped.append(Dropped(start, end, f"still for {end - start:.2f} s only (shortest kept: "
                                               f"{settings.min_duration:g} s)"))
    return kept, dropped


def _joint_still_runs(joint: JointSamples, settings: StillSettings) -> list[tuple[float, float]]:
    """Intervals [first, last sample time] of consecutive still samples of one joint, split at gaps."""
    t, v = joint.times, joint.values
    if t.size == 0:
        return []
    h = 0.5 * settings.window
    speed = np.abs(np.interp(t + h, t, v) - np.interp(t - h, t, v)) / settings.window
    inside = (t - h >= t[0]) & (t + h <= t[-1])  # ends of the recording: speed unknown
    still = inside & (speed < settings.speed)
    gap_after = np.append(np.diff(t) > settings.max_gap, True)
    runs, start = [], None
    for i in range(t.size):
        if still[i] and start is None:
            start = i
        if start is not None and (not still[i] or gap_after[i]):
            last = i if still[i] else i - 1
            if last >= start:
                runs.append((float(t[start]), float(t[last])))
            start = None
    return runs


def _intersect(a: list[tuple[float, float]], b: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Intersection of two sorted lists of disjoint intervals."""
    out, i, j = [], 0, 0
    while i < len(a) and j < len(b):
        start, end = max(a[i][0], b[j][0]), min(a[i][1], b[j][1])
        if start <= end:
            out.append((start, end))
        if a[i][1] < b[j][1]:
            i += 1
        else:
            j += 1
    return out


# ----------------------------------------------------------------------------- averaging


def _phase_row(recording: Recording, start: float, end: float, settings: StillSettings):
    """(phase, joints, points, orientation) of one still phase, or why it is dropped."""
    a, b = start + settings.settle, end - settings.settle
    joints, counts = [], []
    for joint in recording.joints:
        inside = (joint.times >= a) & (joint.times <= b)
        counts.append(int(inside.sum()))
        joints.append(float(np.mean(joint.values[inside])) if inside.any() else np.nan)
    if min(counts) == 0:
        return Dropped(start, end, f"no joint reading left after leaving out {settings.settle:g} s at each end")
    ma, mb = a + settings.tolerance, b - settings.tolerance
    points, samples, spread = [], [], 0.0
    orientation = np.full(4, np.nan)
    for measured in recording.measured:
        inside = (measured.times >= ma) & (measured.times <= mb)
        samples.append(int(inside.sum()))
        if not inside.any():
            points.append(np.full(3, np.nan))
            continue
        positions = measured.positions[inside]
        mean = positions.mean(axis=0)
        distance = float(np.max(np.linalg.norm(positions - mean, axis=1)))
        if distance > settings.max_spread:
            return Dropped(start, end, f"{measured.source} strayed {distance * 1e3:.3g} mm from its mean while the "
                                       f"joints were still (limit {settings.max_spread * 1e3:g} mm)")
        spread = max(spread, distance)
        points.append(mean)
        if measured.is_pose:
            orientation, turn = _mean_quaternion(measured.quaternions[inside])
            if turn > settings.max_rotation_spread:
                return Dropped(start, end, f"{measured.source} strayed {turn * 1e3:.3g} mrad from its mean "
                                           f"orientation while the joints were still (limit "
                                           f"{settings.max_rotation_spread * 1e3:g} mrad)")
    if max(samples) == 0:
        sources = ", ".join(m.source for m in recording.measured)
        return Dropped(start, end, f"no sample of {sources} within the phase (time stamps matched to "
                                   f"±{settings.tolerance:g} s)")
    phase = Phase(a, b, min(counts), tuple(samples), spread)
    return phase, np.array(joints), np.array(points), orientation


def _mean_quaternion(quaternions: np.ndarray) -> tuple[np.ndarray, float]:
    """The average unit quaternion (x, y, z, w, w >= 0) and the largest angle of a sample from it [rad].

    The average is the principal eigenvector of ``sum q q^T`` (Markley et
    al.), which ignores each sample's sign (q and -q are one rotation).
    """
    q = quaternions / np.linalg.norm(quaternions, axis=1, keepdims=True)
    _, vectors = np.linalg.eigh(q.T @ q)
    mean = vectors[:, -1]
    mean = -mean if mean[3] < 0 else mean
    angle = 2.0 * np.arccos(np.clip(np.abs(q @ mean), 0.0, 1.0))
    return mean, float(np.max(angle))
