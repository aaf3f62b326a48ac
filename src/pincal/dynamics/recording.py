"""A recording for dynamic identification: a clock, joint positions and joint torques.

What a CSV file (:mod:`pincal.dynamics.recording_csv`) or a ROS bag
(:mod:`pincal.dynamics.recording_bag`) holds, already through the
transmission (:mod:`pincal.dynamics.transmission`): joint-side positions
and torques in chain order. Nothing is filtered or resampled here; that is
:mod:`pincal.dynamics.signals`.
"""

from __future__ import annotations

from dataclasses import field, replace

import numpy as np

from pincal.records import dataclass
from pincal.errors import DataError


@dataclass(frozen=True)
class Payload:
    """A rigid payload on the tool frame.

    Attributes:
        parameters: Its 10 standard parameters about the tool frame origin, in the tool frame
            (see :mod:`pincal.dynamics.bodies`), or None when it is unknown and identified.
    """

    parameters: np.ndarray | None = None

    @property
    def known(self) -> bool:
        return self.parameters is not None

    @classmethod
    def point_mass(cls, mass: float, centre: np.ndarray) -> "Payload":
        """A point mass [kg] at ``centre`` [m] in the tool frame."""
        c = np.asarray(centre, dtype=float)
        second = mass * np.outer(c, c)
        rotational = np.trace(second) * np.eye(3) - second
        return cls(np.array([mass, *(mass * c), rotational[0, 0], rotational[0, 1], rotational[1, 1],
                             rotational[0, 2], rotational[1, 2], rotational[2, 2]]))


@dataclass(frozen=True, eq=False)
class TorqueRecording:
    """One recording, joint side, chain order.

    Attributes:
        source: The file (or bag) it was read from, for messages.
        joint_names: The chain joints.
        times: (N,) sample times [s], strictly increasing.
        positions: (N, n) joint readings [rad, m].
        torques: (N, n) joint torques [N m, N]; a joint without an effort column is NaN throughout.
        velocities: (N, n) the recorded joint velocities [rad/s, m/s] (only checked, never used: positions
            are differentiated), or None.
        model_torques: (N, n) the controller's own model torque [N m, N], or None.
        lines: (N,) 1-based file line (or message number) of each sample.
        clock: ``"recorded"`` or ``"stated rate"`` (a file without a time column).
        payload: The payload carried throughout, or None.
        notes: What the reader noticed (ignored columns, converted signals).
    """

    source: str
    joint_names: tuple[str, ...]
    times: np.ndarray
    positions: np.ndarray
    torques: np.ndarray
    velocities: np.ndarray | None = None
    model_torques: np.ndarray | None = None
    lines: np.ndarray | None = None
    clock: str = "recorded"
    payload: Payload | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        n = len(self.times)
        if self.lines is None:
            object.__setattr__(self, "lines", np.arange(2, n + 2))
        for name in ("positions", "torques", "velocities", "model_torques"):
            value = getattr(self, name)
            if value is not None and value.shape != (n, len(self.joint_names)):
                raise ValueError(f"{name} must be ({n}, {len(self.joint_names)}), not {value.shape}")

    @property
    def n_samples(self) -> int:
        return len(self.times)

    @property
    def measured_joints(self) -> np.ndarray:
        """(n,) True for the joints whose torque is recorded."""
        return ~np.all(np.isnan(self.torques), axis=0)

    def rows(self, start: int, stop: int, label: str | None = None) -> "TorqueRecording":
        """Samples ``start`` to ``stop - 1`` (0-based, as a Python slice), the source labelled with them."""
        if not 0 <= start < stop <= self.n_samples:
            raise DataError(f"{self.source}: rows={start}-{stop} is outside its {self.n_samples} samples "
                            f"(0 to {self.n_samples})")
        pick = slice(start, stop)

        def cut(a):
            return None if a is None else a[pick]

        return replace(self, source=label or f"{self.source} rows {start}-{stop}", times=self.times[pick],
                       positions=self.positions[pick], torques=self.torques[pick], velocities=cut(self.velocities),
                       model_torques=cut(self.model_torques), lines=self.lines[pick])

    def split(self, fraction: float) -> tuple["TorqueRecording", "TorqueRecording"]:
        """The first ``1 - fraction`` of the samples and the later ``fraction`` (a later time block)."""
        cut = int(round(self.n_samples * (1.0 - fraction)))
        cut = min(max(cut, 1), self.n_samples - 1)
        first = self.rows(0, cut, f"{self.source} (first {100 * (1 - fraction):.0f}%)")
        last = self.rows(cut, self.n_samples, f"{self.source} (last {100 * fraction:.0f}%)")
        return first, last
