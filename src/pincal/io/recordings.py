"""A robot's recording as time series: joint readings and measurements over time, as a bag holds them.

Readers (:mod:`pincal.io.bags`) fill these; :mod:`pincal.campaigns.kinds.still_phases`
turns a calibration run's recording into measurement rows. Times are
seconds from the recording's start.
"""

from __future__ import annotations

import numpy as np

from pincal.records import dataclass

@dataclass(frozen=True)
class JointSamples:
    """Readings of one joint over time.

    Attributes:
        name: Joint name as recorded.
        times: (M,) increasing sample times [s].
        values: (M,) readings [rad] or [m].
    """

    name: str
    times: np.ndarray
    values: np.ndarray


@dataclass(frozen=True)
class MeasuredSamples:
    """One measured point or frame over time, in one measurement frame.

    Attributes:
        source: Where it came from (a topic, or ``tf:PARENT->CHILD``).
        frame: The measurement frame it is expressed in (a ROS ``frame_id``).
        times: (M,) increasing sample times [s].
        positions: (M, 3) positions in the measurement frame [m].
        quaternions: (M, 4) unit quaternions (x, y, z, w) of the measured
            frame in the measurement frame, or None for points.
    """

    source: str
    frame: str
    times: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray | None = None

    @property
    def is_pose(self) -> bool:
        return self.quaternions is not None


@dataclass(frozen=True)
class Recording:
    """Joint readings and measurements over one recording.

    Attributes:
        source: The recording's file or folder.
        joints: One series per joint, in the order first recorded.
        measured: The measured points (markers 1..K) or one measured frame.
        notes: What the reader chose or noticed (time sources), for the report.
    """

    source: str
    joints: tuple[JointSamples, ...]
    measured: tuple[MeasuredSamples, ...]
    notes: tuple[str, ...] = ()

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)
