r"""Fixed unknown points (a ball in a socket, a probe in a cone or a hole): the tool point is there.

Row ``i`` says that marker ``k``'s point was at the named fixed point
``P_j`` (in the measurement frame, i.e. the fixture's frame; estimated).
Nothing is measured but the joint readings: every row naming ``P_j`` puts
the tool point at the same place. The residual is formed in the URDF root
frame,

.. math:: r_i = \left(B^{-1} P_j - T_{tool}(q_i; \phi)\, p_k\right) / \sigma,

so that moving the fixture frame and its points together (a gauge: no row
sees it) leaves every residual exactly as it is, and the Jacobian has that
direction in its null space. With fixed points alone the overall scale is
not observable (as for planes); a known distance between two points fixes it.
"""

from __future__ import annotations

from dataclasses import field, replace

import numpy as np

from pincal.records import dataclass
from pincal.model.kinematics import add_joint_error_columns, joint_error_features, measurement_frame_state, tool_points_in_frame
from pincal.model.parametrisation import Parametrisation
from pincal.model.twists import parameter_twists


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
class FixedPoints:
    """The tool point at named fixed points, at N configurations.

    Attributes:
        joint_positions: (N, n) joint readings in chain order [rad] / [m].
        points: (N,) name of the fixed point in each row.
        sigma: Standard deviation of the tool point's position at a point, per coordinate [m].
        marker: Index of the marker point that sits in the point (0 = marker 1).
        session: The session (fixture placement) the rows belong to.
    """

    joint_positions: np.ndarray
    points: tuple[str, ...]
    sigma: float = 1e-5
    marker: int = 0
    session: str = ""
    _last: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    tool_kind = "points"
    group_size = 3
    n_frames = 0
    plane_names = ()

    @property
    def n_markers(self) -> int:
        return self.marker + 1

    @property
    def n_rows(self) -> int:
        return len(self.points)

    @property
    def n_residuals(self) -> int:
        return 3 * self.n_rows

    @property
    def point_names(self) -> tuple[str, ...]:
        return tuple(sorted(set(self.points)))

    def group_rows(self) -> np.ndarray:
        return np.arange(self.n_rows)

    def subset(self, rows: np.ndarray) -> "FixedPoints":
        rows = np.arange(self.n_rows)[rows]
        return replace(self, joint_positions=self.joint_positions[rows], points=tuple(self.points[i] for i in rows))

    def predict(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(N, 3) the tool point in the measurement frame [m]."""
        state = measurement_frame_state(self._last, param, phi, self.joint_positions)
        marker = param.tool_points(phi)[self.marker]
        return tool_points_in_frame(param, state, marker[None])[0].T

    def position_errors(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(N, 3) the fixed point minus the tool point, in the URDF root frame [m]."""
        return -point_offsets(self, param, phi)[0]

    def compute_error(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        return -point_offsets(self, param, phi)[0].reshape(-1) / self.sigma

    def linearize(self, param: Parametrisation, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residuals and the Jacobian of the tool point's offset from its fixed point (root frame)."""
        offsets, transposed = point_offsets(self, param, phi, weight=1.0 / self.sigma)
        return -offsets.reshape(-1) / self.sigma, transposed.reshape(param.size, -1).T


def point_offsets(model, param: Parametrisation, phi: np.ndarray, weight: float | None = None):
    """The tool point minus its fixed point, ``d = T_tool p - B^{-1} P`` (N, 3), in the URDF root frame [m].

    ``model`` has ``joint_positions``, ``points`` (names), ``marker`` and a
    ``_last`` cache. With ``weight``, also the transposed Jacobian of ``d``
    times ``weight``, (P, N, 3): joint columns from the parameter twists
    rotated into the root frame; base columns (step ``B exp6(delta)``, which
    moves the point to ``exp6(-delta) B^{-1} P``) ``[I, -[y]x]``; marker
    columns the tool frame's axes; point columns ``-R_B^T``.
    """
    state = measurement_frame_state(model._last, param, phi, model.joint_positions)
    base = param.base_placement(phi)
    rotation, translation = base.rotation, base.translation
    marker = param.tool_points(phi)[model.marker]
    tool = tool_points_in_frame(param, state, marker[None])  # (1, 3, N), measurement frame
    index = _point_index(model, param)
    fixed = phi[param.point_slice].reshape(-1, 3)[index]  # (N, 3), measurement frame
    x = (tool[0].T - translation) @ rotation  # rows: R^T (m - t)
    y = (fixed - translation) @ rotation
    if weight is None:
        return x - y, None
    n_rows = len(index)
    transposed = np.zeros((param.size, n_rows, 3))
    q = param.base_slice.stop
    transposed[:q] = parameter_twists(param, phi, state, weight).point_velocities(tool)[:, :, 0] @ rotation
    add_joint_error_columns(param, transposed, joint_error_features(model._last, param, model.joint_positions))
    b = param.base_slice.start
    transposed[b : b + 3] = weight * np.eye(3)[:, None, :]
    transposed[b + 3 : b + 6] = weight * np.cross(np.eye(3)[:, None, :], y[None])  # e_j x y
    axes = state.rotate(len(param.links) - 1, weight * param.robot.tool_in_last_joint.rotation.T)  # (3, 3, N)
    start = param.tool_slice.start + 3 * model.marker
    transposed[start : start + 3] = axes.transpose(0, 2, 1) @ rotation
    for k in range(len(param.points)):
        rows = index == k
        start = param.point_slice.start + 3 * k
        transposed[start : start + 3, rows] = -weight * rotation[:, None, :]
    return x - y, transposed


def _point_index(model, param: Parametrisation) -> np.ndarray:
    """(N,) index in ``param.points`` of each row's point (kept for the parametrisation's point names)."""
    key = ("point index", param.points)
    if key not in model._last:
        position = {name: k for k, name in enumerate(param.points)}
        model._last[key] = np.array([position[name] for name in model.points], dtype=int)
    return model._last[key]
