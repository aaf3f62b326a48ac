r"""A camera's intrinsics: the pinhole and its radial/tangential distortion, in OpenCV's convention.

A point ``X = (X, Y, Z)`` in the camera frame (``z`` along the optical axis,
``x`` to the right of the image, ``y`` down) is seen at pixel

.. math::

    x' = X/Z,\ y' = Y/Z,\ r^2 = x'^2 + y'^2,\
    \rho = \frac{1 + k_1 r^2 + k_2 r^4 + k_3 r^6}{1 + k_4 r^2 + k_5 r^4 + k_6 r^6}

    x'' = x' \rho + 2 p_1 x' y' + p_2 (r^2 + 2 x'^2), \quad y'' = y' \rho + p_1 (r^2 + 2 y'^2) + 2 p_2 x' y'

    u = f_x x'' + c_x, \quad v = f_y y'' + c_y

(OpenCV's ``projectPoints`` with ``distCoeffs = (k1, k2, p1, p2, k3)``, ROS's
``plumb_bob``, where ``k4 = k5 = k6 = 0``; with the eight coefficients
``(k1, k2, p1, p2, k3, k4, k5, k6)``, OpenCV's rational model, ROS's
``rational_polynomial``). Pixel ``(0, 0)`` is the centre of the top-left pixel.

The intrinsics as one vector (what a fit estimates): ``fx, fy, cx, cy`` [px],
then the distortion coefficients (dimensionless) in the order above
(:data:`PLUMB_BOB`, :data:`RATIONAL`). :func:`project` and
:func:`intrinsics_jacobian` work on that vector, so that a fit never builds
(and checks) a camera at every step.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from pincal.records import dataclass
from pincal.errors import DataError

#: The intrinsics' names in vector order: the plumb_bob model, and the rational one.
PLUMB_BOB = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")
RATIONAL = PLUMB_BOB + ("k4", "k5", "k6")


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics [px] and distortion of a camera.

    Attributes:
        fx, fy: Focal lengths [px].
        cx, cy: Principal point [px].
        distortion: (5,) k1, k2, p1, p2, k3 (fewer are padded with zeros), or (8,) with k4, k5, k6 (rational).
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
        if len(self.distortion) > 5 and len(self.distortion) != 8:
            raise DataError(f"camera '{self.name}': {len(self.distortion)} distortion coefficients; pincal reads "
                            "the plumb_bob model (k1, k2, p1, p2, k3) and the rational one (k1, k2, p1, p2, k3, k4, "
                            "k5, k6)")
        padded = tuple(float(v) for v in self.distortion)
        object.__setattr__(self, "distortion", padded + (0.0,) * (5 - len(padded)) if len(padded) <= 5 else padded)

    @property
    def rational(self) -> bool:
        """True for the rational distortion model (eight coefficients)."""
        return len(self.distortion) == 8

    @property
    def names(self) -> tuple[str, ...]:
        """The names of :attr:`intrinsics`, in order."""
        return RATIONAL if self.rational else PLUMB_BOB

    @property
    def intrinsics(self) -> np.ndarray:
        """(9,) or (12,) fx, fy, cx, cy [px] and the distortion coefficients."""
        return np.array([self.fx, self.fy, self.cx, self.cy, *self.distortion])

    def with_intrinsics(self, values) -> "CameraModel":
        """The same camera (size, name) with the intrinsics ``values`` (checked)."""
        values = [float(v) for v in values]
        return replace(self, fx=values[0], fy=values[1], cx=values[2], cy=values[3], distortion=tuple(values[4:]))

    def as_rational(self) -> "CameraModel":
        """The same camera in the rational model (k4 = k5 = k6 = 0 if it had none)."""
        return self if self.rational else replace(self, distortion=self.distortion + (0.0, 0.0, 0.0))

    @property
    def matrix(self) -> np.ndarray:
        """The 3x3 camera matrix ``K``."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def project(self, points: np.ndarray) -> np.ndarray:
        """(..., 2) pixels of points (..., 3) in the camera frame."""
        return project(self.intrinsics, points)[0]

    def project_with_jacobian(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(..., 2) pixels and (..., 2, 3) their derivative with respect to the point [px/m]."""
        return project(self.intrinsics, points)

    def inside(self, pixels: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(...,) True where pixels (..., 2) fall in the image, ``margin`` [px] from its edges."""
        if not (self.width and self.height):
            return np.all(np.isfinite(pixels), axis=-1)
        u, v = pixels[..., 0], pixels[..., 1]
        return (u >= margin - 0.5) & (u <= self.width - 0.5 - margin) & (v >= margin - 0.5) & \
            (v <= self.height - 0.5 - margin)


@dataclass(frozen=True)
class _Normalised:
    """A point's normalised coordinates and the distortion's parts there (what both derivatives need)."""

    x: np.ndarray
    y: np.ndarray
    r2: np.ndarray
    numerator: np.ndarray
    denominator: np.ndarray
    xd: np.ndarray
    yd: np.ndarray


def _distorted(intrinsics: np.ndarray, points: np.ndarray) -> _Normalised:
    k1, k2, p1, p2, k3, k4, k5, k6 = _coefficients(intrinsics)
    z = points[..., 2]
    x, y = points[..., 0] / z, points[..., 1] / z
    r2 = x * x + y * y
    numerator = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    denominator = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6))
    radial = numerator / denominator
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return _Normalised(x, y, r2, numerator, denominator, xd, yd)


def _coefficients(intrinsics: np.ndarray) -> np.ndarray:
    """(8,) k1, k2, p1, p2, k3, k4, k5, k6 of an intrinsics vector (zeros beyond plumb_bob)."""
    out = np.zeros(8)
    out[: len(intrinsics) - 4] = intrinsics[4:]
    return out


def project(intrinsics: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(..., 2) pixels of points (..., 3) in the camera frame and (..., 2, 3) their derivative [px/m].

    ``intrinsics``: (9,) or (12,) fx, fy, cx, cy and the distortion coefficients (see the module docstring).
    """
    fx, fy, cx, cy = intrinsics[:4]
    k1, k2, p1, p2, k3, k4, k5, k6 = _coefficients(intrinsics)
    n = _distorted(intrinsics, points)
    x, y, r2 = n.x, n.y, n.r2
    radial = n.numerator / n.denominator
    rising = k1 + r2 * (2.0 * k2 + 3.0 * r2 * k3)  # d(numerator)/d(r2)
    falling = k4 + r2 * (2.0 * k5 + 3.0 * r2 * k6)  # d(denominator)/d(r2)
    slope = (rising - radial * falling) / n.denominator  # d(radial)/d(r2)
    pixels = np.stack([fx * n.xd + cx, fy * n.yd + cy], axis=-1)
    distorted = np.empty(points.shape[:-1] + (2, 2))  # d(xd, yd)/d(x, y)
    distorted[..., 0, 0] = radial + 2.0 * x * x * slope + 2.0 * p1 * y + 6.0 * p2 * x
    distorted[..., 0, 1] = 2.0 * x * y * slope + 2.0 * p1 * x + 2.0 * p2 * y
    distorted[..., 1, 0] = distorted[..., 0, 1]
    distorted[..., 1, 1] = radial + 2.0 * y * y * slope + 6.0 * p1 * y + 2.0 * p2 * x
    z = points[..., 2]
    normalised = np.zeros(points.shape[:-1] + (2, 3))  # d(x, y)/dX
    normalised[..., 0, 0] = normalised[..., 1, 1] = 1.0 / z
    normalised[..., 0, 2], normalised[..., 1, 2] = -x / z, -y / z
    jacobian = np.einsum("...ij,...jk->...ik", distorted, normalised)
    jacobian[..., 0, :] *= fx
    jacobian[..., 1, :] *= fy
    return pixels, jacobian


def intrinsics_jacobian(intrinsics: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(..., 2, K) the pixels' derivative with respect to the K intrinsics at points (..., 3) in the camera frame."""
    fx, fy = intrinsics[:2]
    n = _distorted(intrinsics, points)
    x, y, r2 = n.x, n.y, n.r2
    out = np.zeros(points.shape[:-1] + (2, len(intrinsics)))
    out[..., 0, 0], out[..., 1, 1] = n.xd, n.yd  # fx, fy
    out[..., 0, 2] = out[..., 1, 3] = 1.0  # cx, cy
    radial = n.numerator / n.denominator
    rational = len(intrinsics) == 12
    for column, power in ((4, 1), (5, 2), (8, 3)):  # k1, k2, k3: d(radial) = r2^p / denominator
        rate = r2**power / n.denominator
        out[..., 0, column], out[..., 1, column] = fx * x * rate, fy * y * rate
    if rational:
        for column, power in ((9, 1), (10, 2), (11, 3)):  # k4, k5, k6: d(radial) = -radial r2^p / denominator
            rate = -radial * r2**power / n.denominator
            out[..., 0, column], out[..., 1, column] = fx * x * rate, fy * y * rate
    out[..., 0, 6], out[..., 1, 6] = fx * 2.0 * x * y, fy * (r2 + 2.0 * y * y)  # p1
    out[..., 0, 7], out[..., 1, 7] = fx * (r2 + 2.0 * x * x), fy * 2.0 * x * y  # p2
    return out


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
