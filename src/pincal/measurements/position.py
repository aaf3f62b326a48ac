r"""Marker positions measured in the measurement frame (laser tracker, mocap).

For row ``i`` and marker ``k`` the model predicts

.. math:: m_{ik} = B \, T_{tool}(q_i; \phi) \, p_k

with ``B`` the URDF root in the measurement frame and ``p_k`` the marker's
point in the tool frame. The residual is measured minus predicted [m],
divided by the stated noise ``sigma`` so that rows of several instruments
can be stacked.
"""

from __future__ import annotations

from dataclasses import field, replace
from functools import cached_property

import numpy as np

from pincal.records import dataclass
from pincal.model.kinematics import (add_joint_error_columns, joint_error_features, measurement_frame_state,
                               tool_points_in_frame)
from pincal.model.parametrisation import Parametrisation
from pincal.model.twists import parameter_twists
from pincal.model.split_jacobian import RawSplit


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
class PositionMeasurements:
    """Marker positions at N robot configurations.

    Attributes:
        joint_positions: (N, n) joint readings in chain order [rad] / [m].
        points: (N, K, 3) measured marker positions in the measurement frame
            [m]; NaN where a marker was not seen.
        sigma: Standard deviation of one measured coordinate [m].
        payload: (N,) payload mass per row [kg] for joint error models that use
            it (compliance), or None (the model's own payload).
        session: The session (instrument placement) the rows belong to.
    """

    joint_positions: np.ndarray
    points: np.ndarray
    sigma: float = 1e-5
    payload: np.ndarray | None = None
    session: str = ""
    _last: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    #: The tool block this model needs: marker points.
    tool_kind = "points"
    #: Residuals per measured point (one group for robust losses).
    group_size = 3
    n_frames = 0
    plane_names = ()
    point_names = ()

    def group_rows(self) -> np.ndarray:
        """Row index of each residual group (seen markers, row-major)."""
        return np.nonzero(self.seen)[0]

    def subset(self, rows: np.ndarray):
        """The same instrument restricted to ``rows`` (indices or mask)."""
        payload = None if self.payload is None else self.payload[rows]
        return replace(self, joint_positions=self.joint_positions[rows], points=self.points[rows], payload=payload)

    @property
    def n_rows(self) -> int:
        return self.points.shape[0]

    @property
    def n_markers(self) -> int:
        return self.points.shape[1]

    @cached_property
    def seen(self) -> np.ndarray:
        """(N, K) True where the marker was measured (read only: asked at every evaluation)."""
        seen = np.all(np.isfinite(self.points), axis=2)
        seen.flags.writeable = False
        return seen

    @property
    def n_residuals(self) -> int:
        return 3 * int(self.seen.sum())

    def predict(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(N, K, 3) predicted marker positions in the measurement frame [m]."""
        return tool_points_in_frame(param, self._state(param, phi), self._tool_points(param, phi)).transpose(2, 0, 1)

    def _tool_points(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(K, 3) the points this model measures: the first K of the parametrisation's markers."""
        return param.tool_points(phi)[: self.n_markers]

    def _state(self, param: Parametrisation, phi: np.ndarray):
        return measurement_frame_state(self._last, param, phi, self.joint_positions, self.payload)

    def errors(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(N, K, 3) measured minus predicted positions [m] (NaN where unseen)."""
        return self.points - self.predict(param, phi)

    def position_errors(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(R, 3) measured minus predicted position of every seen marker [m]."""
        return self.errors(param, phi)[self.seen]

    def registration_targets(self) -> np.ndarray:
        """(N, K, 3) measured points for the closed-form start (NaN where unseen)."""
        return self.points

    def compute_error(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """Weighted residual vector (measured - predicted) / sigma over seen markers."""
        return self.errors(param, phi)[self.seen].reshape(-1) / self.sigma

    def linearize(self, param: Parametrisation, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Weighted residual and its Jacobian d(predicted)/d(phi) / sigma.

        The base columns are for the local step ``B exp6(delta)`` (see
        :meth:`Parametrisation.retract`). The Jacobian is built transposed, one
        contiguous row per parameter, and returned as its (F-ordered) transpose.

        Returns:
            (M,) residuals and (M, P) Jacobian, M = 3 x seen markers.
        """
        # The chain is evaluated in the measurement frame: every column comes out in it.
        state = self._state(param, phi)
        predicted = tool_points_in_frame(param, state, self._tool_points(param, phi))  # (K, 3, N)
        weight = 1.0 / self.sigma
        transposed = np.zeros((param.size, self.n_rows, self.n_markers, 3))  # (P, N, K, 3)
        twists = parameter_twists(param, phi, state, weight)
        twists.point_velocities(predicted, out=transposed[: param.base_slice.stop])
        if param.has_joint_errors:
            add_joint_error_columns(param, transposed, joint_error_features(self._last, param, self.joint_positions, self.payload))
        tool_axes = state.rotate(len(param.links) - 1, weight * param.robot.tool_in_last_joint.rotation.T)
        for k in range(self.n_markers):
            start = param.tool_slice.start + 3 * k
            transposed[start : start + 3, :, k] = tool_axes.transpose(0, 2, 1)
        seen = self.seen
        residual = (self.points - predicted.transpose(2, 0, 1))[seen].reshape(-1) * weight
        if not seen.all():
            transposed = transposed[:, seen]
        return residual, transposed.reshape(param.size, -1).T

    def linearize_split(self, param: Parametrisation, phi: np.ndarray) -> RawSplit:
        """:meth:`linearize` with the marker columns kept apart (:mod:`pincal.fit.local_blocks`).

        Marker ``k``'s three columns are zero but on its own residuals, where
        they are the tool frame's axes: each residual gets its three values,
        and the dense part holds every other parameter. Nothing of size
        rows x markers x markers is formed.
        """
        state = self._state(param, phi)
        predicted = tool_points_in_frame(param, state, self._tool_points(param, phi))  # (K, 3, N)
        weight = 1.0 / self.sigma
        tool = param.tool_slice
        columns = np.r_[0 : tool.start, tool.stop : param.size]
        transposed = np.zeros((columns.size, self.n_rows, self.n_markers, 3))  # (C, N, K, 3)
        twists = parameter_twists(param, phi, state, weight)
        twists.point_velocities(predicted, out=transposed[: param.base_slice.stop])
        if param.has_joint_errors:
            features = joint_error_features(self._last, param, self.joint_positions, self.payload)
            weights = np.arange(param.error_slice.start, param.error_slice.stop) - (tool.stop - tool.start)
            transposed[weights] = transposed[param.error_offset_rows] * features[:, :, None, None]
        tool_axes = state.rotate(len(param.links) - 1, weight * param.robot.tool_in_last_joint.rotation.T)
        local = np.broadcast_to(tool_axes.transpose(2, 1, 0)[:, None], (self.n_rows, self.n_markers, 3, 3))
        starts = np.broadcast_to((tool.start + 3 * np.arange(self.n_markers))[None, :, None],
                                 (self.n_rows, self.n_markers, 3))
        seen = self.seen
        residual = (self.points - predicted.transpose(2, 0, 1))[seen].reshape(-1) * weight
        if seen.all():  # no gathering: the (F-ordered) transpose of the rows as they are
            return RawSplit(residual, transposed.reshape(columns.size, -1).T, columns, starts.reshape(-1),
                            local.reshape(-1, 3), grid=(self.n_rows, self.n_markers))
        dense = transposed[:, seen].reshape(columns.size, -1).T
        return RawSplit(residual, dense, columns, starts[seen].reshape(-1), local[seen].reshape(-1, 3))
