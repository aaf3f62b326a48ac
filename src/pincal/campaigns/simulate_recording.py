"""A simulated recording of a measurement campaign: what a bag of a real one holds.

The robot holds each configuration of a campaign still for ``still``
seconds while the instrument measures, then moves to the next one in
``move`` seconds along a smooth (cosine) profile in joint space. Joint
readings come at ``joint_rate``, measurements at ``measure_rate``. While the
robot is still, every measurement sample is the campaign's measured value of
that row (so that averaging gives it back exactly); while it moves, the
true robot's noise-free measurement at the moving configuration. A marker
not seen in a row (NaN) sends nothing during that still phase.

Usage::

    campaign = pincal.simulate_campaign(truth, 20, 20e-6, rng)
    recording = simulate_recording(truth, campaign)
    write_bag("out/run", recording, storage="mcap")
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pincal.records import dataclass
from pincal.measurements import PoseMeasurements, PositionMeasurements
from pincal.io.recordings import JointSamples, MeasuredSamples, Recording
from pincal.campaigns.simulate import Truth
from pincal.transforms import quaternion_xyzw


@dataclass(frozen=True)
class Timing:
    """Timing of a simulated recording [s] and its sample rates [Hz].

    Attributes:
        still: How long each configuration is held.
        move: How long each move between configurations takes.
        joint_rate: Joint readings per second.
        measure_rate: Measurement samples per second.
        clock_offset: Added to the measurement time stamps (an instrument
            clock running ahead of the robot's) [s].
    """

    still: float = 1.0
    move: float = 1.5
    joint_rate: float = 100.0
    measure_rate: float = 50.0
    clock_offset: float = 0.0


def simulate_recording(
    truth: Truth,
    campaign: PositionMeasurements | PoseMeasurements,
    sources: Sequence[str] | None = None,
    frame: str = "tracker",
    timing: Timing = Timing(),
) -> Recording:
    """The recording of ``campaign`` (measured on ``truth``) as time series.

    Args:
        truth: The simulated robot that was measured.
        campaign: Marker positions (K markers) or poses of a measured frame.
        sources: One topic per marker (default ``/tracker/marker1`` ...) or
            for the pose (default ``/tracker/pose``); ``tf:PARENT->CHILD``
            is allowed for a pose.
        frame: The measurement frame's name (``frame_id``).
        timing: Durations and rates.
    """
    q = np.asarray(campaign.joint_positions, float)
    period = timing.still + timing.move
    joint_times = np.arange(0.0, len(q) * period - timing.move, 1.0 / timing.joint_rate)
    measure_times = np.arange(0.0, len(q) * period - timing.move, 1.0 / timing.measure_rate)
    joints = _configurations(q, joint_times, timing)
    readings = tuple(JointSamples(j.name, joint_times, joints[:, k]) for k, j in enumerate(truth.robot.chain))
    rows = _still_row(measure_times, len(q), timing)
    moving = _configurations(q, measure_times, timing)[rows < 0]
    stamps = measure_times + timing.clock_offset
    if isinstance(campaign, PoseMeasurements):
        measured = (_pose_samples(truth, campaign, rows, moving, stamps, (sources or ["/tracker/pose"])[0], frame),)
    else:
        names = sources or [f"/tracker/marker{k + 1}" for k in range(campaign.points.shape[1])]
        points = np.empty((len(measure_times), len(names), 3))
        points[rows >= 0] = np.asarray(campaign.points)[rows[rows >= 0]]
        points[rows < 0] = truth.measure(moving)
        measured = tuple(
            MeasuredSamples(name, frame, stamps[seen], points[seen, k])
            for k, name in enumerate(names)
            for seen in [np.isfinite(points[:, k, 0])]
        )
    return Recording("simulated", readings, measured)


def _still_row(times: np.ndarray, n_rows: int, timing: Timing) -> np.ndarray:
    """The campaign row held at each time, or -1 while moving."""
    period = timing.still + timing.move
    row = np.minimum((times // period).astype(int), n_rows - 1)
    return np.where(times - row * period <= timing.still, row, -1)


def _configurations(q: np.ndarray, times: np.ndarray, timing: Timing) -> np.ndarray:
    """Joint readings at ``times``: held at each row, then a cosine blend to the next one."""
    period = timing.still + timing.move
    row = np.minimum((times // period).astype(int), len(q) - 1)
    phase = np.clip((times - row * period - timing.still) / timing.move, 0.0, 1.0)
    blend = 0.5 * (1.0 - np.cos(np.pi * phase))
    following = q[np.minimum(row + 1, len(q) - 1)]
    return q[row] + blend[:, None] * (following - q[row])


def _pose_samples(truth, campaign, rows, moving, stamps, source, frame) -> MeasuredSamples:
    positions = np.empty((len(rows), 3))
    rotations = np.empty((len(rows), 3, 3))
    held = rows >= 0
    positions[held] = campaign.positions[rows[held]]
    rotations[held] = campaign.rotations[rows[held]]
    positions[~held], rotations[~held] = truth.measure_poses(moving)
    quaternions = np.array([quaternion_xyzw(r) for r in rotations])
    return MeasuredSamples(source, frame, stamps, positions, quaternions)
