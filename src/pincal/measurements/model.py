"""The surface every measurement model offers: a residual block over one session's parameters."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from pincal.model.parametrisation import Parametrisation


class MeasurementModel(Protocol):
    """What the problem, the solver, the robust loss and the reports need from a model.

    A model is evaluated on the parametrisation of its session (a
    single-session one: see :mod:`pincal.fit.sessions`). Residuals are
    ``(measured - predicted) / sigma``; ``linearize`` gives them with the
    Jacobian of the prediction, in the same units.

    Attributes:
        session: Name of the session (instrument or fixture placement) the rows belong to.
        tool_kind: ``"points"`` (marker points), ``"pose"`` (measured frames' poses) or ``"image"``
            (image points through a measured frame).
        group_size: Residuals per group (a measured point, a pose): robust losses weigh groups.
        n_markers: Marker points the model needs on the tool (0 for poses).
        n_frames: Measured frames it needs on the tool.
        plane_names: Planes it needs in the measurement frame.
        point_names: Fixed points it needs in the measurement frame.
        sigma: Its stated noise [m].
    """

    session: str
    tool_kind: str
    group_size: int
    n_markers: int
    n_frames: int
    plane_names: tuple[str, ...]
    point_names: tuple[str, ...]
    sigma: float

    @property
    def n_rows(self) -> int: ...

    @property
    def n_residuals(self) -> int: ...

    def compute_error(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray: ...

    def linearize(self, param: Parametrisation, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def predict(self, param: Parametrisation, phi: np.ndarray): ...

    def position_errors(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray: ...

    def group_rows(self) -> np.ndarray: ...

    def subset(self, rows: np.ndarray) -> "MeasurementModel": ...
