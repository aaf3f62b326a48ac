r"""Full poses of a frame on the tool (camera on a marker board, marker triads).

For row ``i`` the model predicts the measured frame's pose in the
measurement frame, :math:`P_i = B \, T_{tool}(q_i; \phi) \, X`, with ``X``
the measured frame in the tool frame (estimated). The residual stacks the
position error [m] and the orientation error
:math:`\log_3(R_{pred}^T R_{meas})` [rad] times a lever [m], so one radian
weighs like ``lever`` metres; both are divided by ``sigma``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin

from pincal.kinematics import add_joint_error_columns, joint_error_features, measurement_frame_state
from pincal.parametrisation import Parametrisation
from pincal.twists import parameter_twists


@dataclass(frozen=True)
class PoseMeasurements:
    """Measured poses at N robot configurations.

    Attributes:
        joint_positions: (N, n) joint readings in chain order [rad] / [m].
        positions: (N, 3) measured frame origin in the measurement frame [m].
        rotations: (N, 3, 3) measured frame orientation in the measurement frame.
        sigma: Standard deviation of one position coordinate [m].
        lever: Length [m] that converts orientation errors into position-like errors.
        payload: (N,) payload mass per row [kg] for joint error models that use it, or None.
    """

    joint_positions: np.ndarray
    positions: np.ndarray
    rotations: np.ndarray
    sigma: float = 1e-4
    lever: float = 0.1
    payload: np.ndarray | None = None
    _last: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    #: The tool block this model needs: the measured frame's placement.
    tool_kind = "pose"
    #: Residuals per measured pose (one group for robust losses).
    group_size = 6

    def group_rows(self) -> np.ndarray:
        """Row index of each residual group."""
        return np.arange(self.n_rows)

    def subset(self, rows: np.ndarray):
        """The same instrument restricted to ``rows`` (indices or mask)."""
        payload = None if self.payload is None else self.payload[rows]
        return replace(self, joint_positions=self.joint_positions[rows], positions=self.positions[rows],
                       rotations=self.rotations[rows], payload=payload)

    @property
    def n_rows(self) -> int:
        return self.positions.shape[0]

    @property
    def n_residuals(self) -> int:
        return 6 * self.n_rows

    def predict(self, param: Parametrisation, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predicted (N, 3) positions [m] and (N, 3, 3) orientations in the measurement frame."""
        return self._pose(param, phi, self._state(param, phi))

    def _state(self, param: Parametrisation, phi: np.ndarray):
        return measurement_frame_state(self._last, param, phi, self.joint_positions, self.payload)

    def position_errors(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(N, 3) measured minus predicted origin of the measured frame [m]."""
        return self.positions - self.predict(param, phi)[0]

    def orientation_errors(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(N, 3) rotation vectors log3(R_pred^T R_meas) [rad], in the predicted frame."""
        rotations = self.predict(param, phi)[1]
        return np.array([pin.log3(r.T @ m) for r, m in zip(rotations, self.rotations)])

    def registration_targets(self) -> np.ndarray:
        """(N, 1, 3) measured origins for the closed-form start."""
        return self.positions[:, None, :]

    def compute_error(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """Weighted residual: position error and lever x orientation error, per row."""
        positions, rotations = self.predict(param, phi)
        return self._residual(positions, rotations)

    def linearize(self, param: Parametrisation, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Weighted residual and Jacobian of the prediction (orientation in the predicted frame).

        The measured-frame columns are for the local step ``X exp6(delta)``.
        Built transposed, one contiguous row per parameter (see the position model).
        """
        state = self._state(param, phi)
        positions, rotations = self._pose(param, phi, state)
        weight = 1.0 / self.sigma
        transposed = np.zeros((param.size, self.n_rows, 6))  # (P, N, 6)
        twists = parameter_twists(param, phi, state, weight)
        joints = slice(0, param.base_slice.stop)
        transposed[joints, :, :3] = twists.point_velocities(positions.T[None])[:, :, 0]
        # Orientation errors are in the predicted frame: carry the rates into it.
        transposed[joints, :, 3:] = self.lever * np.einsum("nji,qnj->qni", rotations, twists.angular_rows())
        if param.has_joint_errors:
            add_joint_error_columns(param, transposed, joint_error_features(self._last, param, self.joint_positions, self.payload))
        frame = param.frame_slice
        transposed[frame.start : frame.start + 3, :, :3] = weight * rotations.transpose(2, 0, 1)
        transposed[frame.start + 3 : frame.stop, :, 3:] = weight * self.lever * np.eye(3)[:, None, :]
        return self._residual(positions, rotations), transposed.reshape(param.size, -1).T

    def _pose(self, param, phi, state):
        """Position and orientation of the measured frame, from a chain state in the measurement frame."""
        tool = param.robot.tool_in_last_joint * param.tool_placement(phi)
        last = len(param.links) - 1
        position = state.transform(last, tool.translation[None])[0].T
        return position, state.rotate(last, tool.rotation.T).transpose(2, 1, 0)

    def _residual(self, positions: np.ndarray, rotations: np.ndarray) -> np.ndarray:
        position_error = self.positions - positions
        relative = np.einsum("nji,njk->nik", rotations, self.rotations)
        orientation_error = np.array([pin.log3(r) for r in relative])
        return np.concatenate([position_error, self.lever * orientation_error], axis=1).reshape(-1) / self.sigma
