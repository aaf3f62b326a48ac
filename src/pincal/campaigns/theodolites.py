"""Simulated theodolite campaigns: stations around the robot sighting tool targets, and a scale bar on the tool.

Each station is a session: levelled (its ``z`` is the URDF root's ``z``, up),
its horizontal circle's zero anywhere, standing ``distance`` from the root
at instrument height. Every station sights every target at every row (the
robot holds still while all stations read), with Gaussian angle noise.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin

from pincal.measurements.bearing import Bearings, angles_of
from pincal.campaigns.simulate import Truth, free_joint_positions
from pincal.transforms import rot_z, se3


def station_truths(truth: Truth, n_stations: int, rng: np.random.Generator, distance: float = 3.0,
                   height: float = 0.5) -> list[Truth]:
    """The truth as seen from ``n_stations`` levelled stations spread around the robot (bases: root in station)."""
    out = []
    start = rng.uniform(0.0, 2.0 * np.pi)
    for k in range(n_stations):
        azimuth = start + 2.0 * np.pi * (k + rng.uniform(-0.1, 0.1)) / max(n_stations, 4)  # 90 deg apart for two
        place = np.array([distance * np.cos(azimuth), distance * np.sin(azimuth), height])
        station = se3(rot_z(rng.uniform(-np.pi, np.pi)), place)
        out.append(replace(truth, base=station.inverse()))
    return out


def scale_bar_truth(truth: Truth, length: float = 1.0, extra: int = 1, rng: np.random.Generator | None = None) -> Truth:
    """The truth with targets: marker 1 near the flange, then the bar's two ends ``length`` apart, then ``extra``."""
    rng = rng or np.random.default_rng(0)
    ends = np.array([[-length / 2, 0.0, 0.08], [length / 2, 0.0, 0.08]])
    near = rng.uniform(-0.08, 0.08, (1 + extra, 3)) + np.array([0.0, 0.0, 0.06])
    return replace(truth, tool_points=np.vstack([near[:1], ends, near[1:]]))


def simulate_bearings(
    truths: list[Truth], n_rows: int, noise: float, rng: np.random.Generator, names=None, collision=None,
) -> list[Bearings]:
    """Angles of every target from every station at the same ``n_rows`` random configurations [rad]."""
    names = names or [f"st{k + 1}" for k in range(len(truths))]
    q = free_joint_positions(truths[0].robot, n_rows, rng, 0.05, collision)
    out = []
    for truth, name in zip(truths, names):
        angles = angles_of(truth.measure(q)) + rng.normal(0.0, noise, (n_rows, truth.tool_points.shape[0], 2))
        angles[..., 0] = np.mod(angles[..., 0], 2.0 * np.pi)
        out.append(Bearings(q, angles, max(noise, 1e-12), session=name))
    return out


def mean_range(truths: list[Truth], joint_positions: np.ndarray) -> float:
    """Mean distance [m] from the stations to the targets."""
    return float(np.mean([np.linalg.norm(t.measure(joint_positions), axis=2).mean() for t in truths]))


__all__ = ["station_truths", "scale_bar_truth", "simulate_bearings", "mean_range", "pin"]
