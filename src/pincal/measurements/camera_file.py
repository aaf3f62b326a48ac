"""Read a camera's intrinsics: ROS ``camera_info`` YAML, or a simple YAML / JSON file.

ROS ``camera_info`` (what ``camera_calibration`` writes): ``image_width``,
``image_height``, ``camera_name``, ``camera_matrix: {rows: 3, cols: 3, data:
[fx, 0, cx, 0, fy, cy, 0, 0, 1]}``, ``distortion_model: plumb_bob`` and
``distortion_coefficients: {rows: 1, cols: 5, data: [k1, k2, p1, p2, k3]}``
(or ``rational_polynomial`` with eight: ``k1, k2, p1, p2, k3, k4, k5, k6``;
the rectification and projection matrices are not used: image points are
of the raw, distorted image).

Simple file: ``fx, fy, cx, cy`` [px], optional ``distortion: [k1, k2, p1,
p2, k3]`` (eight for the rational model), ``width``, ``height`` [px] and
``name``. JSON is YAML, so a JSON file of the same keys reads too.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from pincal.errors import DataError
from pincal.io.safe_yaml import load_yaml, shown
from pincal.measurements.camera import CameraModel

#: ROS's names of the distortion models read: 5 coefficients, and OpenCV's rational model of 8.
DISTORTION_MODELS = ("plumb_bob", "rational_polynomial")


def read_camera(path: str | os.PathLike) -> CameraModel:
    """The camera of ``path`` (one ``error:``-ready :class:`DataError` naming the file and key if malformed)."""
    data = load_yaml(path, "camera file")
    if not isinstance(data, dict):
        raise DataError(f"{path}: a camera file holds a mapping (camera_info or fx, fy, cx, cy), not {shown(data)}")
    if "camera_matrix" in data:
        return _camera_info(path, data)
    missing = [k for k in ("fx", "fy", "cx", "cy") if k not in data]
    if missing:
        raise DataError(f"{path}: no key {', '.join(repr(k) for k in missing)} (a camera file is ROS camera_info "
                        "YAML, or fx, fy, cx, cy with an optional distortion list)")
    distortion = data.get("distortion", [])
    return _camera(path, [_number(path, k, data[k]) for k in ("fx", "fy", "cx", "cy")],
                   _numbers(path, "distortion", distortion), data.get("width", 0), data.get("height", 0),
                   str(data.get("name", Path(path).stem)))


def _camera_info(path, data: dict) -> CameraModel:
    matrix = _numbers(path, "camera_matrix.data", _matrix_data(path, data, "camera_matrix"))
    if len(matrix) != 9:
        raise DataError(f"{path}, key 'camera_matrix.data': {len(matrix)} numbers, a 3x3 matrix has 9")
    fx, skew, cx, zero_a, fy, cy, zero_b, zero_c, one = matrix
    if skew != 0.0 or zero_a != 0.0 or zero_b != 0.0 or zero_c != 0.0 or one != 1.0:
        raise DataError(f"{path}, key 'camera_matrix.data': not a camera matrix [fx, 0, cx, 0, fy, cy, 0, 0, 1] "
                        "(skew is not supported)")
    model = data.get("distortion_model", "plumb_bob")
    if model not in DISTORTION_MODELS:
        raise DataError(f"{path}, key 'distortion_model': '{shown(model)}' is not supported (plumb_bob and "
                        "rational_polynomial are)")
    distortion = _numbers(path, "distortion_coefficients.data", _matrix_data(path, data, "distortion_coefficients")
                          if "distortion_coefficients" in data else [])
    if model == "rational_polynomial" and len(distortion) != 8:
        raise DataError(f"{path}, key 'distortion_coefficients.data': {len(distortion)} numbers, the "
                        "rational_polynomial model has 8 (k1, k2, p1, p2, k3, k4, k5, k6)")
    if model == "plumb_bob" and distortion and len(distortion) != 5:  # padding a short list would be a guess
        raise DataError(f"{path}, key 'distortion_coefficients.data': {len(distortion)} numbers, the plumb_bob "
                        "model has 5 (k1, k2, p1, p2, k3)")
    return _camera(path, [fx, fy, cx, cy], distortion, data.get("image_width", 0), data.get("image_height", 0),
                   str(data.get("camera_name", Path(path).stem)))


def _camera(path, intrinsics: list[float], distortion: list[float], width, height, name: str) -> CameraModel:
    for key, value in (("width", width), ("height", height)):
        if not isinstance(value, int) or isinstance(value, bool) or value < 0:
            raise DataError(f"{path}, key '{key}': the image size is a whole number of pixels, not {shown(value)}")
    try:
        return CameraModel(*intrinsics, tuple(distortion), width, height, name)
    except DataError as exc:
        raise DataError(f"{path}: {exc}") from None


def _matrix_data(path, data: dict, key: str):
    block = data[key]
    if not isinstance(block, dict) or "data" not in block:
        raise DataError(f"{path}, key '{key}': a matrix with rows, cols and data")
    return block["data"]


def _numbers(path, key: str, values) -> list[float]:
    if not isinstance(values, list):
        raise DataError(f"{path}, key '{key}': a list of numbers, not {shown(values)}")
    return [_number(path, key, v) for v in values]


def _number(path, key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise DataError(f"{path}, key '{key}': {shown(value)} is not a finite number")
    return float(value)


def camera_info_bytes(camera: CameraModel) -> bytes:
    """The camera as ROS ``camera_info`` YAML (what :func:`read_camera` reads back exactly)."""
    matrix = [camera.fx, 0.0, camera.cx, 0.0, camera.fy, camera.cy, 0.0, 0.0, 1.0]
    lines = [
        f"image_width: {camera.width}", f"image_height: {camera.height}", f"camera_name: {camera.name or 'camera'}",
        "camera_matrix:", "  rows: 3", "  cols: 3", f"  data: [{', '.join(repr(float(v)) for v in matrix)}]",
        f"distortion_model: {DISTORTION_MODELS[camera.rational]}", "distortion_coefficients:", "  rows: 1",
        f"  cols: {len(camera.distortion)}",
        f"  data: [{', '.join(repr(float(v)) for v in camera.distortion)}]",
    ]
    if camera.width and camera.height:  # what image_proc's rectification reads: the raw camera, unrectified
        lines += ["rectification_matrix:", "  rows: 3", "  cols: 3",
                  "  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]",
                  "projection_matrix:", "  rows: 3", "  cols: 4",
                  f"  data: [{camera.fx!r}, 0.0, {camera.cx!r}, 0.0, 0.0, {camera.fy!r}, {camera.cy!r}, 0.0, 0.0, 0.0, "
                  "1.0, 0.0]"]
    return ("\n".join(lines) + "\n").encode()


def target_bytes(layout) -> bytes:
    """A target file (see :mod:`pincal.measurements.target_file`) of the (J, 3) points ``layout`` [m]."""
    return ("x,y,z\n" + "".join(",".join(repr(float(v)) for v in point) + "\n" for point in layout)).encode()
