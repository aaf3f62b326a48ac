r"""A camera's intrinsics as parameters: where they start, and what a camera file says of them.

Where they start: without a camera file, OpenCV's own calibration
(``cv2.calibrateCamera``, Zhang's method: a homography per view, then the
reprojection error minimised over the intrinsics and every view's pose) on
the same detections, each view with its board's pose free. The fit then
refines them with the hand-eye, the board's placement and the kinematics,
where every view's pose is tied to the joint readings instead.

What a camera file says (``intrinsics=prior``): its values, each within
:math:`\sigma_i = s / \max |\partial u / \partial c_i|`, the derivative
taken over the image's corners and edge midpoints: every coefficient on its
own moves no point of the image by more than ``s`` pixels (``prior-px``,
1 px by default) per standard deviation. A residual block like the joints'
prior (:class:`IntrinsicsPrior`), of the camera's session.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pincal.records import dataclass
from pincal.errors import DataError
from pincal.measurements.camera import CameraModel, intrinsics_jacobian
from pincal.model.parametrisation import Parametrisation

#: Views (images with enough points) OpenCV's calibration needs to start the intrinsics.
MIN_VIEWS = 4
#: Points in a view for it to count.
MIN_POINTS = 6


@dataclass(frozen=True)
class CameraStart:
    """The intrinsics a fit starts from, and where they came from.

    Attributes:
        camera: The camera (intrinsics, size, name).
        source: ``"calibrateCamera"`` or the camera file's path.
        rms: calibrateCamera's reprojection RMS [px] (NaN for a file).
        views: The views calibrateCamera used (0 for a file).
    """

    camera: CameraModel
    source: str
    rms: float = float("nan")
    views: int = 0


def calibrate_camera(layout: np.ndarray, pixels: np.ndarray, width: int, height: int, rational: bool = False,
                     name: str = "camera", where: str = "") -> CameraStart:
    """OpenCV's intrinsics from the views of a planar target: ``cv2.calibrateCamera`` on every usable view.

    Args:
        layout: (J, 3) the target's points in its frame [m] (z = 0: planar).
        pixels: (N, J, 2) their pixels per view [px], NaN where not seen.
        width: The image's width [px].
        height: The image's height [px].
        rational: Estimate the rational distortion model (k4, k5, k6 too).
        name: The camera's name.
        where: The data's file, for messages.

    Raises:
        DataError: A target that is not planar, or fewer than :data:`MIN_VIEWS` views.
    """
    import cv2

    if np.ptp(layout[:, 2]) > 1e-9 * max(np.ptp(layout), 1e-12):
        raise DataError(f"{where}: estimating the camera's intrinsics without a camera file needs a planar target "
                        "(a board); give the camera (camera=FILE) to start them from")
    seen = np.all(np.isfinite(pixels), axis=2)
    views = [i for i in range(len(pixels)) if seen[i].sum() >= MIN_POINTS]
    if len(views) < MIN_VIEWS:
        raise DataError(f"{where}: the target is seen in {len(views)} images ({MIN_POINTS} points or more each); "
                        f"estimating the camera's intrinsics needs {MIN_VIEWS} or more")
    objects = [layout[seen[i]].astype(np.float32) for i in views]
    images = [pixels[i][seen[i]].astype(np.float32) for i in views]
    flags = cv2.CALIB_RATIONAL_MODEL if rational else 0
    rms, matrix, distortion, _, _ = cv2.calibrateCamera(objects, images, (width, height), None, None, flags=flags)
    coefficients = distortion.reshape(-1)[: 8 if rational else 5]
    try:
        camera = CameraModel(matrix[0, 0], matrix[1, 1], matrix[0, 2], matrix[1, 2], tuple(coefficients), width,
                             height, name)
    except DataError:
        raise DataError(f"{where}: OpenCV's camera calibration failed on these images (no finite intrinsics)") from None
    return CameraStart(camera, "calibrateCamera", float(rms), len(views))


def prior_sigmas(camera: CameraModel, prior_px: float) -> np.ndarray:
    """(K,) each intrinsic's standard deviation: it alone moves no image point by more than ``prior_px`` [px]."""
    width = camera.width or 2.0 * camera.cx + 1.0
    height = camera.height or 2.0 * camera.cy + 1.0
    u, v = np.meshgrid([-0.5, width / 2, width - 0.5], [-0.5, height / 2, height - 0.5])
    rays = np.column_stack([(u.ravel() - camera.cx) / camera.fx, (v.ravel() - camera.cy) / camera.fy, np.ones(9)])
    rates = np.abs(intrinsics_jacobian(camera.intrinsics, rays)).max(axis=(0, 1))
    return prior_px / rates


@dataclass(frozen=True)
class IntrinsicsPrior:
    """The camera file's intrinsics as a residual block of its session: ``(given - c) / sigma``.

    Attributes:
        session: The camera's session.
        values: (K,) the given intrinsics.
        sigmas: (K,) their standard deviations (:func:`prior_sigmas`).
    """

    session: str
    values: np.ndarray
    sigmas: np.ndarray

    group_size = 1

    @property
    def n_residuals(self) -> int:
        return len(self.values)

    def compute_error(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        return (self.values - param.intrinsics(phi)) / self.sigmas

    def linearize(self, param: Parametrisation, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        jacobian = np.zeros((len(self.values), param.size))
        jacobian[np.arange(len(self.values)), np.arange(param.camera_slice.start, param.camera_slice.stop)] = \
            1.0 / self.sigmas
        return self.compute_error(param, phi), jacobian


def intrinsics_priors(models: Sequence) -> tuple[IntrinsicsPrior, ...]:
    """The prior blocks of the image models whose intrinsics are held to their camera file (one per session)."""
    out: dict[str, IntrinsicsPrior] = {}
    for model in models:
        if getattr(model, "intrinsics", "fixed") == "prior" and model.session not in out:
            out[model.session] = IntrinsicsPrior(model.session, model.camera.intrinsics,
                                                 prior_sigmas(model.camera, model.prior_px))
    return tuple(out.values())
