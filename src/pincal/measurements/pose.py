r"""Full poses of a frame on the tool (camera on a marker board, marker triads).

For row ``i`` the model predicts the measured frame's pose in the
measurement frame, :math:`P_i = B \, T_{tool}(q_i; \phi) \, X`, with ``X``
the measured frame in the tool frame (estimated). The residual stacks the
position error [m] and the orientation error
:math:`\log_3(R_{pred}^T R_{meas})` [rad] times a lever [m], so one radian
weighs like ``lever`` metres; both are divided by ``sigma``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from pincal.kinematics import chain_state, joint_angular_columns, joint_columns
from pincal.parametrisation import Parametrisation
from pincal.transforms import skew


@dataclass(frozen=True)
class PoseMeasurements:
    """Measured poses at N robot configurations.

    Attributes:
        joint_positions: (N, n) joint readings in chain order [rad] / [m].
        positions: (N, 3) measured frame origin in the measurement frame [m].
        rotations: (N, 3, 3) measured frame orientation in the measurement frame.
        sigma: Standard deviation of one position coordinate [m].
        lever: Length [m] that converts orientation errors into position-like errors.
    """

    joint_positions: np.ndarray
    positions: np.ndarray
    rotations: np.ndarray
    sigma: float = 1e-4
    lever: float = 0.1

    #: The tool block this model needs: the measured frame's placement.
    tool_kind = "pose"
    #: Residuals per measured pose (one group for robust losses).
    group_size = 6

    def group_rows(self) -> np.ndarray:
        """Row index of each residual group."""
        return np.arange(self.n_rows)

    def subset(self, rows: np.ndarray):
        """The same instrument restricted to ``rows`` (indices or mask)."""
        return replace(self, joint_positions=self.joint_positions[rows], positions=self.positions[rows], rotations=self.rotations[rows])

    @property
    def n_rows(self) -> int:
        return self.positions.shape[0]

    @property
    def n_residuals(self) -> int:
        return 6 * self.n_rows

    def predict(self, param: Parametrisation, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predicted (N, 3) positions [m] and (N, 3, 3) orientations in the measurement frame."""
        state = chain_state(param.robot, param.joint_placements(phi), self.joint_positions, jacobian=False)
        return self._pose(param, phi, state)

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
        """Weighted residual and Jacobian of the prediction (orientation in the predicted frame)."""
        state = chain_state(param.robot, param.joint_placements(phi), self.joint_positions)
        positions, rotations = self._pose(param, phi, state)
        base, tool = param.base_placement(phi), param.robot.tool_in_last_joint
        origin_in_root = (positions - base.translation) @ base.rotation
        linear = joint_columns(param, phi, state, origin_in_root[:, None, :])[:, 0]  # (N, 3, P) root frame
        angular = joint_angular_columns(param, phi, state)
        tool_rotation = state.rotations[:, -1] @ tool.rotation @ param.tool_placement(phi).rotation  # root frame
        t = param.frame_slice
        linear[:, :, t.start : t.start + 3] = tool_rotation
        angular[:, :, t.start + 3 : t.stop] = tool_rotation
        linear[:, :, param.base_slice] = np.concatenate(
            [np.broadcast_to(np.eye(3), origin_in_root.shape + (3,)), -skew(origin_in_root)], axis=-1
        )
        angular[:, :, param.base_slice.start + 3 : param.base_slice.stop] = np.eye(3)
        linear = np.einsum("ij,njp->nip", base.rotation, linear)
        # Orientation errors are expressed in the predicted frame: rotate root-frame rates into it.
        angular = np.einsum("nji,njp->nip", np.einsum("ij,njk->nik", base.rotation.T, rotations), angular)
        jac = np.concatenate([linear, self.lever * angular], axis=1) / self.sigma
        return self._residual(positions, rotations), jac.reshape(-1, param.size)

    def _pose(self, param, phi, state):
        base, tool = param.base_placement(phi), param.robot.tool_in_last_joint * param.tool_placement(phi)
        r = state.rotations[:, -1] @ tool.rotation
        p = state.rotations[:, -1] @ tool.translation + state.translations[:, -1]
        return p @ base.rotation.T + base.translation, np.einsum("ij,njk->nik", base.rotation, r)

    def _residual(self, positions: np.ndarray, rotations: np.ndarray) -> np.ndarray:
        position_error = self.positions - positions
        relative = np.einsum("nji,njk->nik", rotations, self.rotations)
        orientation_error = np.array([pin.log3(r) for r in relative])
        return np.concatenate([position_error, self.lever * orientation_error], axis=1).reshape(-1) / self.sigma
