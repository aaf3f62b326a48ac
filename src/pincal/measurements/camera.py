r"""A calibrated camera: pinhole intrinsics and radial/tangential distortion in OpenCV's convention.

A point ``X = (X, Y, Z)`` in the camera frame (``z`` along the optical axis,
``x`` to the right of the image, ``y`` down) is seen at pixel

.. math::

    x' = X/Z,\ y' = Y/Z,\ r^2 = x'^2 + y'^2,\ \rho = 1 + k_1 r^2 + k_2 r^4 + k_3 r^6

    x'' = x' \rho + 2 p_1 x' y' + p_2 (r^2 + 2 x'^2), \quad y'' = y' \rho + p_1 (r^2 + 2 y'^2) + 2 p_2 x' y'

    u = f_x x'' + c_x, \quad v = f_y y'' + c_y

(OpenCV's ``projectPoints`` with ``distCoeffs = (k1, k2, p1, p2, k3)``, ROS's
``plumb_bob``). Pixel ``(0, 0)`` is the centre of the top-left pixel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pincal.errors import DataError


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics [px] and distortion (k1, k2, p1, p2, k3) of a camera.

    Attributes:
        fx, fy: Focal lengths [px].
        cx, cy: Principal point [px].
        distortion: (5,) k1, k2, p1, p2, k3 (fewer are padded with zeros).
        width, height: Image size [px] (0: unknown; then no point is refused as outside).
        name: The camera's name (from its file).
    """

    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    width: int = 0
    height: int = 0
    name: str = ""

    def __post_init__(self) -> None:
        values = (self.fx, self.fy, self.cx, self.cy, *self.distortion)
        if not all(np.isfinite(v) for v in values) or self.fx <= 0 or self.fy <= 0:
            raise DataError(f"camera '{self.name}': focal lengths must be positive and every intrinsic finite")
        if len(self.distortion) > 5:
            raise DataError(f"camera '{self.name}': {len(self.distortion)} distortion coefficients; pincal reads "
                            "the plumb_bob model (k1, k2, p1, p2, k3)")
        object.__setattr__(self, "distortion", tuple(float(v) for v in self.distortion) + (0.0,) * (5 - len(self.distortion)))

    @property
    def matrix(self) -> np.ndarray:
        """The 3x3 camera matrix ``K``."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def project(self, points: np.ndarray) -> np.ndarray:
        """(..., 2) pixels of points (..., 3) in the camera frame."""
        return self.project_with_jacobian(points)[0]

    def project_with_jacobian(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(..., 2) pixels and (..., 2, 3) their derivative with respect to the point [px/m]."""
        k1, k2, p1, p2, k3 = self.distortion
        z = points[..., 2]
        x, y = points[..., 0] / z, points[..., 1] / z
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        slope = k1 + r2 * (2.0 * k2 + 3.0 * r2 * k3)  # d(radial)/d(r2)
        xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        pixels = np.stack([self.fx * xd + self.cx, self.fy * yd + self.cy], axis=-1)
        distorted = np.empty(points.shape[:-1] + (2, 2))  # d(xd, yd)/d(x, y)
        distorted[..., 0, 0] = radial + 2.0 * x * x * slope + 2.0 * p1 * y + 6.0 * p2 * x
        distorted[..., 0, 1] = 2.0 * x * y * slope + 2.0 * p1 * x + 2.0 * p2 * y
        distorted[..., 1, 0] = 2.0 * x * y * slope + 2.0 * p1 * x + 2.0 * p2 * y
        distorted[..., 1, 1] = radial + 2.0 * y * y * slope + 6.0 * p1 * y + 2.0 * p2 * x
        normalised = np.zeros(points.shape[:-1] + (2, 3))  # d(x, y)/dX
        normalised[..., 0, 0] = normalised[..., 1, 1] = 1.0 / z
        normalised[..., 0, 2], normalised[..., 1, 2] = -x / z, -y / z
        jacobian = np.einsum("...ij,...jk->...ik", distorted, normalised)
        jacobian[..., 0, :] *= self.fx
        jacobian[..., 1, :] *= self.fy
        return pixels, jacobian

    def inside(self, pixels: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(...,) True where pixels (..., 2) fall in the image, ``margin`` [px] from its edges."""
        if not (self.width and self.height):
            return np.all(np.isfinite(pixels), axis=-1)
        u, v = pixels[..., 0], pixels[..., 1]
        return (u >= margin - 0.5) & (u <= self.width - 0.5 - margin) & (v >= margin - 0.5) & \
            (v <= self.height - 0.5 - margin)


def target_in_camera(camera, layout: np.ndarray, pixels: np.ndarray):
    """The target frame's placement in the camera frame from its points' pixels (OpenCV's PnP), or None.

    ``layout`` (J, 3) in the target frame [m], ``pixels`` (J, 2). A planar
    target needs 4 points, another 6; None if there are fewer or PnP fails.
    """
    import cv2
    import pinocchio as pin

    planar = np.linalg.svd(layout - layout.mean(axis=0), compute_uv=False)[-1] < 1e-9 * max(np.ptp(layout), 1e-12) \
        if len(layout) >= 3 else True
    if len(layout) < (4 if planar else 6):
        return None
    ok, rotation, translation = cv2.solvePnP(layout.astype(np.float64), pixels.astype(np.float64), camera.matrix,
                                             np.array(camera.distortion), flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok or not np.all(np.isfinite(rotation)) or not np.all(np.isfinite(translation)):
        return None
    return pin.SE3(pin.exp3(rotation.reshape(3)), translation.reshape(3))
