"""The cameras of image rows, as calibrated: intrinsics with their uncertainty, where they started, the camera file.

One entry per camera (session) of image rows: its mount, how its
intrinsics were taken (``fixed``, ``prior``, ``free``), their values at the
solution with standard deviations (null when fixed or not identified), the
values they started from (OpenCV's ``calibrateCamera`` on the same
detections, with its reprojection RMS, or the camera file) and the image
size. :func:`calibrated_cameras` gives each as a
:class:`~pincal.measurements.camera.CameraModel`, for ``--camera-out``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pincal.measurements import is_kind

if TYPE_CHECKING:
    from pincal.measurements.camera import CameraModel
    from pincal.measurements.image import ImagePoints


def _image_models(result) -> list[tuple[ImagePoints, object, np.ndarray, np.ndarray]]:
    """(model, its session's parametrisation, its parameters, indices of its camera block in the whole vector)."""
    out = []
    for model in result.problem.measurements:
        inner, view = getattr(model, "model", model), getattr(model, "view", None)
        if not is_kind(inner, "ImagePoints"):
            continue
        if view is None:
            param, local, indices = result.param, result.phi, np.arange(result.param.size)
        else:
            param, local, indices = view.param, view.local(result.phi), view.indices
        out.append((inner, param, local, indices[param.camera_slice]))
    return out


def calibrated_cameras(result) -> dict[str, CameraModel]:
    """Session name ('' for one session) -> the camera of its image rows at the solution."""
    out = {}
    for model, param, local, _ in _image_models(result):
        out.setdefault(model.session, model.camera.with_intrinsics(model.camera_intrinsics(param, local)))
    return out


def cameras_section(result) -> list[dict]:
    """The report's ``cameras``: per camera of image rows, its intrinsics as calibrated and where they started."""
    out, seen = [], set()
    for model, param, local, indices in _image_models(result):
        if model.session in seen:
            continue
        seen.add(model.session)
        values = model.camera_intrinsics(param, local)
        identified = result.identifiability.identified[indices] if indices.size else np.zeros(0, bool)
        std = [float(result.std[i]) if ok else None for i, ok in zip(indices, identified)] if indices.size else \
            [None] * len(values)
        start = model.start
        out.append({
            "session": model.session, "mount": model.mount, "intrinsics": model.intrinsics,
            "distortion_model": "rational_polynomial" if model.camera.rational else "plumb_bob",
            "width": model.camera.width, "height": model.camera.height,
            "values": dict(zip(model.camera.names, (float(v) for v in values))),
            "std": dict(zip(model.camera.names, std)),
            "start": {
                "source": start.source if start is not None else "given",
                "values": dict(zip(model.camera.names, (float(v) for v in model.camera.intrinsics))),
                "reprojection_rms": start.rms if start is not None and start.views else None,
                "views": start.views if start is not None else 0,
            },
        })
    return out


def camera_lines(report: dict) -> list[str]:
    """Summary lines: each estimated camera's focal lengths and principal point with their standard deviations."""
    lines = []
    for camera in report.get("cameras", []):
        if camera["intrinsics"] == "fixed":
            continue
        values, std = camera["values"], camera["std"]
        shown = ", ".join(f"{k} {values[k]:.2f}" + (f" ± {std[k]:.2f}" if std[k] is not None else "")
                          for k in ("fx", "fy", "cx", "cy"))
        name = f" {camera['session']}" if camera["session"] else ""
        started = camera["start"]["source"]
        if camera["start"]["reprojection_rms"] is not None:
            started += f", {camera['start']['reprojection_rms']:.3g} px RMS on {camera['start']['views']} views"
        lines.append(f"  camera{name} ({camera['intrinsics']} intrinsics, started from {started}): {shown} px")
    return lines
