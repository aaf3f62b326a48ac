"""The signal stage: the recorded clock, zero-phase filtering, derivatives of every joint, named problems."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pincal.dynamics.recording import TorqueRecording
from pincal.dynamics.signal_checks import check_signals
from pincal.dynamics.signals import FilterSettings, process
from pincal.dynamics.trajectory import fourier_trajectory
from pincal.errors import DataError


def recording_of(robot, trajectory, times, lag: float = 0.0) -> TorqueRecording:
    q, qd, _ = trajectory.at(times)
    _, lagged, _ = trajectory.at(np.clip(times - lag, 0.0, None))
    torques = np.sin(times)[:, None] * np.ones(robot.n_joints)
    return TorqueRecording("test", robot.joint_names, times, q, torques, lagged)


@pytest.fixture(scope="module")
def panda_trajectory(robots):
    robot = robots("panda", "panda_link8")
    return robot, fourier_trajectory(robot, 20.0, np.random.default_rng(0), harmonics=5, period=10.0)


def test_jittered_clock_gives_every_joints_velocity_and_acceleration(panda_trajectory):
    robot, trajectory = panda_trajectory
    rng = np.random.default_rng(1)
    times = np.concatenate([[0.0], np.cumsum(0.01 * (1 + rng.uniform(-0.23, 0.23, 1999)))])
    times = times[times <= trajectory.duration]
    processed = process(recording_of(robot, trajectory, times))
    assert processed.resampled
    fit = processed.fit
    _, qd, qdd = trajectory.at(fit.times)
    for k in range(robot.n_joints):  # the last joint's acceleration included (FIGAROH leaves it at zero)
        assert np.sqrt(np.mean((fit.qd[:, k] - qd[:, k]) ** 2)) < 2e-3 * np.sqrt(np.mean(qd[:, k] ** 2))
        assert np.sqrt(np.mean((fit.qdd[:, k] - qdd[:, k]) ** 2)) < 1e-2 * np.sqrt(np.mean(qdd[:, k] ** 2))
    # the cut-off follows the motion: 5 harmonics of a 10 s period reach 0.5 Hz
    resolution = 1.0 / 20.0  # [Hz] of the window
    assert processed.bandwidth <= 0.5 + 3 * resolution and processed.cutoff == pytest.approx(5 * processed.bandwidth)
    # scored rows are the recorded instants, away from the ends
    assert set(processed.scored.times) <= set(times) and processed.scored.times[0] > times[0]


def test_a_clock_gap_cuts_the_recording(panda_trajectory):
    robot, trajectory = panda_trajectory
    times = np.arange(0.0, 20.0, 0.01)
    keep = (times < 8.0) | (times > 9.5)
    recording = recording_of(robot, trajectory, times[keep])
    processed = process(recording)
    assert len(processed.pieces) == 2
    checks = check_signals(recording, processed)
    gap = [c for c in checks.checks if c.kind == "gap"]
    assert len(gap) == 1 and "1.52 s" in gap[0].text and "t = 7.99" in gap[0].text
    assert not np.any((processed.fit.times > 8.0) & (processed.fit.times < 9.5))


def test_lagging_velocities_mostly_zero_channels_and_still_joints_are_named(panda_trajectory):
    robot, trajectory = panda_trajectory
    times = np.arange(0.0, 20.0, 0.01)
    recording = recording_of(robot, trajectory, times, lag=0.2)
    torques = recording.torques.copy()
    torques[np.arange(len(times)) % 10 != 0, 5] = 0.0  # zero on 90% of the samples
    positions = recording.positions.copy()
    positions[:, 6] = 0.3  # joint 7 stands still
    recording = replace(recording, torques=torques, positions=positions)
    checks = check_signals(recording, process(recording), tuple(j.prismatic for j in robot.chain))
    kinds = {(c.kind, c.joint) for c in checks.checks}
    assert ("mostly-zero", "panda_joint6") in kinds and checks.unusable.tolist() == [False] * 5 + [True, False]
    assert ("still-joint", "panda_joint7") in kinds
    lag = next(c for c in checks.checks if c.kind == "velocity-lag")
    assert "0.2 s" in lag.text


def test_too_short_or_too_fast_a_recording_is_refused(panda_trajectory):
    robot, trajectory = panda_trajectory
    with pytest.raises(DataError, match="too few samples"):
        process(recording_of(robot, trajectory, np.arange(5) * 0.01))
    with pytest.raises(DataError, match="too few samples to filter at 1 Hz"):
        process(recording_of(robot, trajectory, np.arange(150) * 0.01), FilterSettings(cutoff=1.0))
    with pytest.raises(DataError, match="Nyquist"):
        process(recording_of(robot, trajectory, np.arange(0, 5, 0.01)), FilterSettings(cutoff=80.0))
