"""What plane contacts and distances share: one residual per row, on one marker point."""

from __future__ import annotations

import numpy as np

from pincal.measurements.position import PositionMeasurements


class OneResidualPerRow:
    """Mixin for models whose row ``i`` gives one residual on marker ``self.marker``."""

    tool_kind = "points"
    group_size = 1
    n_frames = 0
    plane_names = ()
    point_names = ()

    @property
    def n_markers(self) -> int:
        return self.marker + 1

    @property
    def n_residuals(self) -> int:
        return self.n_rows

    def group_rows(self) -> np.ndarray:
        return np.arange(self.n_rows)


def unmeasured_points(joint_positions: np.ndarray, n_markers: int) -> PositionMeasurements:
    """Marker positions at these configurations with zero measurements and unit noise (a design probe)."""
    return PositionMeasurements(joint_positions, np.zeros((len(joint_positions), n_markers, 3)), 1.0)
