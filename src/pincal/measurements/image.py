r"""Image points of a target of known layout (a checkerboard, a marker body) in a camera.

Two mounts, both through the pose of a frame on the tool (a measured frame,
``X``, estimated) in the session's measurement frame,
:math:`P_i = B\,T_{tool}(q_i;\phi)\,X`:

* ``fixed`` (eye-to-hand): the camera stands still; its frame is the
  measurement frame (``B`` is the URDF root in the camera frame) and the
  target is on the tool (``X`` is the target in the tool frame). Target
  point ``j`` is in the camera at :math:`P_i\,b_j`.
* ``wrist`` (eye-in-hand): the camera is on the tool (``X`` is the camera in
  the tool frame: the hand-eye transform) and the target stands still; its
  frame is the measurement frame (``B`` is the root in the board frame).
  Board point ``j`` is in the camera at :math:`P_i^{-1} b_j`.

Each point is projected by the camera's model
(:class:`~pincal.measurements.camera.CameraModel`, OpenCV's convention);
residuals are measured minus projected pixels divided by ``sigma`` [px].
The camera's intrinsics are given (``fixed``) or parameters of the session
(``free``, or ``prior``: held to the camera given by
:class:`~pincal.measurements.intrinsics.IntrinsicsPrior`), the camera given
then being where they start; the Jacobian then also holds the projection's
derivatives with respect to them.
The target's known layout fixes the scale. The start is PnP per image
(OpenCV's ``solvePnP``) turned into measured poses of ``X``, registered
like pose rows: the hand-eye start (:mod:`pincal.fit.start_directions`).
"""

from __future__ import annotations

from dataclasses import field, replace

import numpy as np

from pincal.records import dataclass
from pincal.io.boards import grid_corners
from pincal.measurements.camera import CameraModel, intrinsics_jacobian, project, target_in_camera
from pincal.measurements.pose import PoseMeasurements
from pincal.measurements.vocabulary import INTRINSICS, MOUNTS
from pincal.model.parametrisation import Parametrisation


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
class ImagePoints:
    """Pixels of J target points in one camera, at N configurations.

    Attributes:
        joint_positions: (N, n) joint readings in chain order [rad] / [m].
        pixels: (N, J, 2) measured ``u, v`` of each target point [px]; NaN where not detected.
        layout: (J, 3) the target points in the target's frame [m] (known).
        camera: The camera's intrinsics and distortion (with ``intrinsics`` not fixed: where they start).
        mount: ``"fixed"`` or ``"wrist"`` (see :data:`MOUNTS`).
        sigma: Standard deviation of one pixel coordinate [px].
        session: The camera placement (fixed) or board placement (wrist) the rows belong to.
        frame: Which measured frame on the tool is the target (fixed) or the camera (wrist); 0 is the first.
        intrinsics: ``"fixed"``, ``"prior"`` or ``"free"`` (see :data:`INTRINSICS`).
        prior_px: With ``intrinsics="prior"``: how far [px] the given camera may be off at the image's
            edge (:class:`~pincal.measurements.intrinsics.IntrinsicsPrior`).
        start: Where ``camera`` came from (a :class:`~pincal.measurements.intrinsics.CameraStart`), or None.
    """

    joint_positions: np.ndarray
    pixels: np.ndarray
    layout: np.ndarray
    camera: CameraModel
    mount: str = "fixed"
    sigma: float = 0.5
    session: str = ""
    frame: int = 0
    intrinsics: str = "fixed"
    prior_px: float = 1.0
    start: object = field(default=None, compare=False)
    _probe: PoseMeasurements = field(init=False, repr=False, compare=False)

    #: Not "pose": no orientation is measured (the tool block is the measured frames all the same, ``n_frames``).
    tool_kind = "image"
    #: Residuals per image point (one group for robust losses).
    group_size = 2
    n_markers = 0
    plane_names = ()
    point_names = ()

    def __post_init__(self) -> None:
        if self.mount not in MOUNTS:
            raise ValueError(f"mount must be one of {MOUNTS}, not {self.mount!r}")
        if self.intrinsics not in INTRINSICS:
            raise ValueError(f"intrinsics must be one of {INTRINSICS}, not {self.intrinsics!r}")
        n, k = self.pixels.shape[0], self.frame + 1
        rotations = np.tile(np.eye(3), (n, k, 1, 1))
        object.__setattr__(self, "_probe", PoseMeasurements(self.joint_positions, np.zeros((n, k, 3)), rotations,
                                                            1.0, 1.0))

    @property
    def n_frames(self) -> int:
        return self.frame + 1

    @property
    def n_rows(self) -> int:
        return self.pixels.shape[0]

    @property
    def intrinsic_names(self) -> tuple[str, ...]:
        """The camera's intrinsics the session estimates (none when they are fixed)."""
        return () if self.intrinsics == "fixed" else self.camera.names

    def camera_intrinsics(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """The intrinsics vector at ``phi`` (the session's camera block), or the camera's own when fixed."""
        return self.camera.intrinsics if self.intrinsics == "fixed" else param.intrinsics(phi)

    @property
    def seen(self) -> np.ndarray:
        """(N, J) True where the point was detected."""
        return np.all(np.isfinite(self.pixels), axis=2)

    @property
    def n_residuals(self) -> int:
        return 2 * int(self.seen.sum())

    def group_rows(self) -> np.ndarray:
        return np.nonzero(self.seen)[0]

    def subset(self, rows: np.ndarray) -> "ImagePoints":
        return replace(self, joint_positions=self.joint_positions[rows], pixels=self.pixels[rows])

    def in_camera(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(N, J, 3) the target points in the camera frame [m]."""
        positions, rotations = self._probe.predict_frames(param, phi)
        return self._points(positions[:, self.frame], rotations[:, self.frame])

    def predict(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(N, J, 2) projected target points [px]."""
        return project(self.camera_intrinsics(param, phi), self.in_camera(param, phi))[0]

    def pixel_errors(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(R, 2) measured minus projected pixels of every detected point [px]."""
        return (self.pixels - self.predict(param, phi))[self.seen]

    def position_errors(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """(R, 3) pixel errors carried to the point's depth [m], in the camera frame (``z`` error 0)."""
        points = self.in_camera(param, phi)[self.seen]
        errors = self.pixel_errors(param, phi)
        depth = points[:, 2]
        fx, fy = self.camera_intrinsics(param, phi)[:2]
        return np.column_stack([errors[:, 0] * depth / fx, errors[:, 1] * depth / fy, np.zeros(len(depth))])

    def compute_error(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        return self.pixel_errors(param, phi).reshape(-1) / self.sigma

    def linearize(self, param: Parametrisation, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Weighted residuals and Jacobian: projection, then the point in the camera, then the frame's pose.

        The pose model's Jacobian gives the frame's position rate ``dt`` and
        its rotation rate ``w`` in the frame itself (``R exp([w]x)``); a
        fixed camera's point ``R b + t`` moves by ``dt - R [b]x w``, a wrist
        camera's ``R^T (b - t)`` by ``[X]x w - R^T dt``.
        """
        positions, rotations = self._probe.predict_frames(param, phi)
        t, r = positions[:, self.frame], rotations[:, self.frame]
        _, jacobian = self._probe.linearize(param, phi)
        rates = jacobian.reshape(self.n_rows, self.n_frames, 6, -1)[:, self.frame]  # (N, 6, P)
        moves, turns = rates[:, :3], rates[:, 3:]
        points = self._points(t, r)  # (N, J, 3)
        if self.mount == "fixed":
            lever = np.einsum("nab,jbc->njac", r, -_cross_matrices(self.layout))  # -R [b]x, (N, J, 3, 3)
            motion = moves[:, None] + np.einsum("njac,ncp->njap", lever, turns)
        else:
            motion = np.einsum("njac,ncp->njap", _cross_matrices(points), turns)[...] \
                - np.einsum("nba,nbp->nap", r, moves)[:, None]
        seen, intrinsics = self.seen, self.camera_intrinsics(param, phi)
        pixels, projection = project(intrinsics, points[seen])
        jacobian = np.einsum("rij,rjp->rip", projection, motion[seen])
        if self.intrinsics != "fixed":
            jacobian[:, :, param.camera_slice] += intrinsics_jacobian(intrinsics, points[seen])
        return (self.pixels[seen] - pixels).reshape(-1) / self.sigma, jacobian.reshape(-1, param.size) / self.sigma

    def start_poses(self) -> PoseMeasurements:
        """The measured frame's poses in the measurement frame from PnP per image, for the start.

        Images with fewer than 4 (planar target) or 6 detected points, or
        where PnP fails, are left unseen (NaN). The camera is :attr:`camera`
        (where estimated intrinsics start).
        """
        n, k = self.n_rows, self.n_frames
        positions, rotations = np.full((n, k, 3), np.nan), np.full((n, k, 3, 3), np.nan)
        for i in range(n):
            pose = target_in_camera(self.camera, self.layout[self.seen[i]], self.pixels[i][self.seen[i]])
            if pose is None:
                continue
            if self.mount == "wrist":
                pose = pose.inverse()
            positions[i, self.frame], rotations[i, self.frame] = pose.translation, pose.rotation
        return PoseMeasurements(self.joint_positions, positions, rotations, 1.0, 0.1, session=self.session)

    def _points(self, t: np.ndarray, r: np.ndarray) -> np.ndarray:
        if self.mount == "fixed":
            return np.einsum("nab,jb->nja", r, self.layout) + t[:, None]
        return np.einsum("nba,njb->nja", r, self.layout[None] - t[:, None])


def checkerboard(columns: int = 9, rows: int = 6, square: float = 0.03) -> np.ndarray:
    """(columns x rows, 3) inner corners of a checkerboard in its frame [m]: z = 0, centred, row by row
    from the corner at (-x, -y) (the numbering of :mod:`pincal.io.boards`, which detection follows)."""
    return grid_corners(columns, rows, square)


def _cross_matrices(vectors: np.ndarray) -> np.ndarray:
    """(..., 3, 3) the matrices ``[v]x`` of vectors (..., 3)."""
    out = np.zeros(vectors.shape + (3,))
    x, y, z = vectors[..., 0], vectors[..., 1], vectors[..., 2]
    out[..., 0, 1], out[..., 0, 2], out[..., 1, 2] = -z, y, -x
    out[..., 1, 0], out[..., 2, 0], out[..., 2, 1] = z, -y, x
    return out
