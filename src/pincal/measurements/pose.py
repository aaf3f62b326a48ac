r"""Full poses of frames on the tool (camera on a marker board, marker triads).

For row ``i`` and measured frame ``k`` the model predicts the frame's pose
in the measurement frame, :math:`P_{ik} = B \, T_{tool}(q_i; \phi) \, X_k`,
with ``X_k`` the measured frame in the tool frame (estimated). The residual
stacks the position error [m] and the orientation error
:math:`\log_3(R_{pred}^T R_{meas})` [rad] times a lever [m], so one radian
weighs like ``lever`` metres; both are divided by ``sigma``. A frame not
seen in a row (NaN) gives no residual there.
"""

from __future__ import annotations

from dataclasses import field, replace
from functools import cached_property

import numpy as np

from pincal.records import dataclass
from pincal.model.kinematics import add_joint_error_columns, joint_error_features, measurement_frame_state
from pincal.model.parametrisation import Parametrisation
from pincal.model.twists import parameter_twists
from pincal.transforms import log3_rows


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
class PoseMeasurements:
    """Measured poses of K frames at N robot configurations.

    Attributes:
        joint_positions: (N, n) joint readings in chain order [rad] / [m].
        positions: (N, 3) measured frame origins in the measurement frame
            [m] (one measured frame), or (N, K, 3) for K frames, NaN where a
            frame was not seen.
        rotations: (N, 3, 3) measured frame orientations in the measurement
            frame, or (N, K, 3, 3).
        sigma: Standard deviation of one position coordinate [m].
        lever: Length [m] that converts orientation errors into position-like errors.
        payload: (N,) payload mass per row [kg] for joint error models that use it, or None.
        session: The session (instrument placement) the rows belong to.
    """

    joint_positions: np.ndarray
    positions: np.ndarray
    rotations: np.ndarray
    sigma: float = 1e-4
    lever: float = 0.1
    payload: np.ndarray | None = None
    session: str = ""
    _last: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    _frames: tuple = field(default=(), init=False, repr=False, compare=False)

    #: The tool block this model needs: measured frames' placements.
    tool_kind = "pose"
    #: Residuals per measured pose (one group for robust losses).
    group_size = 6
    n_markers = 0
    plane_names = ()
    point_names = ()

    def __post_init__(self) -> None:
        positions, rotations = np.asarray(self.positions, float), np.asarray(self.rotations, float)
        if positions.ndim == 2:  # one measured frame: kept as given, read through the (N, 1, ...) views
            positions, rotations = positions[:, None], rotations[:, None]
        object.__setattr__(self, "_frames", (positions, rotations))

    @property
    def frame_positions(self) -> np.ndarray:
        """(N, K, 3) the measured origins, whatever the shape they were given in."""
        return self._frames[0]

    @property
    def frame_rotations(self) -> np.ndarray:
        """(N, K, 3, 3) the measured orientations."""
        return self._frames[1]

    @property
    def n_frames(self) -> int:
        return self.frame_positions.shape[1]

    @cached_property
    def seen(self) -> np.ndarray:
        """(N, K) True where the frame was measured (read only: asked at every evaluation)."""
        seen = np.all(np.isfinite(self.frame_positions), axis=2) & np.all(np.isfinite(self.frame_rotations), axis=(2, 3))
        seen.flags.writeable = False
        return seen

    def group_rows(self) -> np.ndarray:
        """Row index of each residual group (seen frames, row-major)."""
        return np.nonzero(self.seen)[0]

    def subset(self, rows: np.ndarray):
        """The same instrument restricted to ``rows`` (indices or mask)."""
        payload = None if self.payload is None else self.payload[rows]
        return replace(self, joint_positions=self.joint_positions[rows], positions=self.positions[rows],
                       rotations=self.rotations[rows], payload=payload)

    @property
    def n_rows(self) -> int:
        return self.frame_positions.shape[0]

    @property
    def n_residuals(self) -> int:
        return 6 * int(self.seen.sum())

    def predict(self, param: Parametrisation, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predicted positions [m] and orientations in the measurement frame, shaped as the measured ones."""
        positions, rotations = self.predict_frames(param, phi)
        return (positions[:, 0], rotations[:, 0]) if np.ndim(self.positions) == 2 else (positions, rotations)

    def predict_frames(self, param: Parametrisation, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predicted (N, K, 3) positions [m] and (N, K, 3, 3) orientations in the measurement frame."""
        poses = [self._pose(param, phi, self._state(param, phi), k) for k in range(self.n_frames)]
        return np.stack([p for p, _ in poses], axis=1), np.stack([r for _, r in poses], axis=1)

    def _state(self, param: Parametrisation, phi: np.ndarray):
        return measurement_frame_state(self._last, param, phi, self.joint_positions, self.payload)

    def position_errors(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(R, 3) measured minus predicted origin of every seen frame [m]."""
        return (self.frame_positions - self.predict_frames(param, phi)[0])[self.seen]

    def orientation_errors(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(R, 3) rotation vectors log3(R_pred^T R_meas) [rad] of every seen frame, in the predicted frame."""
        rotations = self.predict_frames(param, phi)[1][self.seen]
        return log3_rows(np.einsum("nji,njk->nik", rotations, self.frame_rotations[self.seen]))

    def registration_targets(self) -> np.ndarray:
        """(N, K, 3) measured origins for the closed-form start (NaN where unseen)."""
        return np.where(self.seen[:, :, None], self.frame_positions, np.nan)

    def compute_error(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """Weighted residual: position error and lever x orientation error, per seen frame."""
        state = self._state(param, phi)
        poses = [self._pose(param, phi, state, k) for k in range(self.n_frames)]
        return self._residual(poses)

    def linearize(self, param: Parametrisation, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Weighted residual and Jacobian of the prediction (orientation in the predicted frame).

        The measured-frame columns are for the local step ``X exp6(delta)``.
        Built transposed, one contiguous row per parameter (see the position model).
        """
        state = self._state(param, phi)
        weight = 1.0 / self.sigma
        transposed = np.zeros((param.size, self.n_rows, self.n_frames, 6))  # (P, N, K, 6)
        twists = parameter_twists(param, phi, state, weight)
        joints = slice(0, param.base_slice.stop)
        poses = []
        for k in range(self.n_frames):
            positions, rotations = self._pose(param, phi, state, k)
            poses.append((positions, rotations))
            transposed[joints, :, k, :3] = twists.point_velocities(positions.T[None])[:, :, 0]
            # Orientation errors are in the predicted frame: carry the rates into it.
            transposed[joints, :, k, 3:] = self.lever * np.einsum("nji,qnj->qni", rotations, twists.angular_rows())
            start = param.frame_slice.start + 6 * k
            transposed[start : start + 3, :, k, :3] = weight * rotations.transpose(2, 0, 1)
            transposed[start + 3 : start + 6, :, k, 3:] = weight * self.lever * np.eye(3)[:, None, :]
        if param.has_joint_errors:
            add_joint_error_columns(param, transposed, joint_error_features(self._last, param, self.joint_positions, self.payload))
        seen = self.seen
        if not seen.all():
            transposed = transposed[:, seen]
        return self._residual(poses), transposed.reshape(param.size, -1).T

    def _pose(self, param, phi, state, k: int):
        """Position and orientation of measured frame ``k``, from a chain state in the measurement frame."""
        tool = param.robot.tool_in_last_joint * param.tool_placement(phi, k)
        last = len(param.links) - 1
        position = state.transform(last, tool.translation[None])[0].T
        return position, state.rotate(last, tool.rotation.T).transpose(2, 1, 0)

    def _residual(self, poses: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
        seen = self.seen
        parts = np.zeros((self.n_rows, self.n_frames, 6))
        for k, (positions, rotations) in enumerate(poses):
            rows = seen[:, k] if not seen[:, k].all() else slice(None)  # no copies when every frame is seen
            parts[rows, k, :3] = self.frame_positions[rows, k] - positions[rows]
            relative = np.einsum("nji,njk->nik", rotations[rows], self.frame_rotations[rows, k])
            parts[rows, k, 3:] = self.lever * log3_rows(relative)
        return (parts if seen.all() else parts[seen]).reshape(-1) / self.sigma
