"""Image points of calibrated cameras: the projection against OpenCV's, Jacobians, camera files, campaigns (b), (c).

(b) two fixed cameras 1.9 m from the tool watching an 8-point marker body on
it, 0.3 px noise, 40 images each; (c) a wrist camera watching a 9 x 6
checkerboard, 0.3 px noise, 40 images. Each starts in closed form (PnP per
image, then the registration of those poses: the hand-eye start) and
predicts the tool-mounted frame's origin on 200 new configurations within
twice what a point campaign of the same rows gives, measuring that origin
with the pixel noise carried to the target's depth; camera 2's placement relative to
camera 1, and the wrist camera's pose over the board at new configurations,
lie within their stated uncertainty.
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pinocchio as pin
import pytest

from test_bearings import CHI2_6
from test_measurement_kinds import assert_jacobian, generic_phi
from pincal.fit.calibration import calibrate
from pincal.campaigns.cameras import (
    CELL_CAMERA, WRIST_CAMERA, board_truth, fixed_camera_truths, looking_at, marker_body,
    simulate_fixed_cameras,
    simulate_wrist_camera,
)
from pincal.errors import DataError
from pincal.measurements.camera_file import camera_info_bytes, read_camera, target_bytes
from pincal.measurements.target_file import board_layout, read_target
from pincal.measurements import PositionMeasurements
from pincal.measurements.camera import CameraModel
from pincal.measurements.image import ImagePoints, checkerboard
from pincal.model.parametrisation import parametrise
from pincal.fit.result import predict_points
from pincal.campaigns.simulate import perturbed_truth
from pincal.transforms import kabsch

ARMS = [("ur10", "tool0"), ("panda", "panda_link8")]
NOISE = 0.3  # px


def test_projection_matches_opencv():
    rng = np.random.default_rng(0)
    for camera in (CELL_CAMERA, WRIST_CAMERA, CameraModel(800.0, 810.0, 300.0, 250.0, (0.2, -0.3, -1e-3, 2e-3, 0.1))):
        points = np.column_stack([rng.uniform(-0.4, 0.4, (300, 2)), rng.uniform(0.5, 2.0, 300)])
        theirs, _ = cv2.projectPoints(points, np.zeros(3), np.zeros(3), camera.matrix, np.array(camera.distortion))
        np.testing.assert_allclose(camera.project(points), theirs[:, 0], rtol=0, atol=1e-9)
        step, (_, jacobian) = 1e-7, camera.project_with_jacobian(points)
        for a in range(3):
            delta = np.zeros(3)
            delta[a] = step
            numeric = (camera.project(points + delta) - camera.project(points - delta)) / (2 * step)
            np.testing.assert_allclose(jacobian[:, :, a], numeric, rtol=1e-6, atol=1e-4)


@pytest.mark.parametrize("name, tool", ARMS)
@pytest.mark.parametrize("mount", ["fixed", "wrist"])
def test_image_jacobians(robots, name, tool, mount):
    robot = robots(name, tool)
    rng = np.random.default_rng(1)
    param = parametrise(robot, 0, "pose", (), 2)
    phi = generic_phi(param, rng)
    layout = marker_body(rng)
    q = robot.random_joint_positions(1, rng, 0.2) + rng.uniform(-0.1, 0.1, (5, len(robot.chain)))
    # Put the camera (fixed) or the board (wrist) where the target is in view at these rows.
    at_root = param.with_base_and_tool(phi, pin.SE3.Identity(), param.tool_placement(phi, 0))
    p, r = ImagePoints(q, np.zeros((5, 8, 2)), layout, WRIST_CAMERA, mount, frame=1)._probe.predict_frames(param, at_root)
    frame = pin.SE3(r[0, 1], p[0, 1])  # the target (fixed) or the camera (wrist) in the root frame at row 0
    if mount == "fixed":
        base = looking_at(frame.translation + np.array([1.2, 0.5, 0.6]), frame.translation).inverse()
    else:
        base = (frame * pin.SE3(pin.exp3(rng.normal(0, 0.2, 3)), np.array([0.02, -0.01, 0.6]))).inverse()
    phi = param.with_base_and_tool(phi, base, param.tool_placement(phi, 0))
    probe = ImagePoints(q, np.zeros((5, 8, 2)), layout, WRIST_CAMERA, mount, NOISE, frame=1)
    pixels = probe.predict(param, phi) + rng.normal(0.0, 2.0, (5, 8, 2))
    pixels[1, 3] = np.nan  # a point not detected
    model = replace(probe, pixels=pixels)
    jacobian = assert_jacobian(model, param, phi)
    assert jacobian.shape == (2 * 39, param.size) and model.n_residuals == 78
    frames = [param.frame_slice.start + i for i in range(6)]
    assert not jacobian[:, frames].any()  # frame 1 (the second) is the target or camera, not frame 0


def test_camera_files(tmp_path):
    info = tmp_path / "camera_info.yaml"
    info.write_text(
        "image_width: 1280\nimage_height: 1024\ncamera_name: wrist\n"
        "camera_matrix:\n  rows: 3\n  cols: 3\n  data: [900.0, 0.0, 641.0, 0.0, 905.0, 509.0, 0.0, 0.0, 1.0]\n"
        "distortion_model: plumb_bob\n"
        "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [-0.25, 0.1, 0.0001, 0.0002, -0.02]\n"
        "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
    )
    assert read_camera(info) == WRIST_CAMERA
    simple = tmp_path / "cell.json"
    simple.write_text('{"fx": 1700, "fy": 1700, "cx": 959.5, "cy": 599.5, "distortion": [-0.12, 0.08, 0.0002, '
                      '-0.0001], "width": 1920, "height": 1200, "name": "cell"}')
    assert read_camera(simple) == CELL_CAMERA
    written = tmp_path / "written.yaml"
    written.write_bytes(camera_info_bytes(WRIST_CAMERA))
    assert read_camera(written) == WRIST_CAMERA
    body = marker_body(np.random.default_rng(2))
    target = tmp_path / "target.csv"
    target.write_bytes(target_bytes(body))
    np.testing.assert_array_equal(read_target(target), body)
    np.testing.assert_array_equal(board_layout("9x6x0.03"), checkerboard(9, 6, 0.03))
    assert checkerboard(9, 6, 0.03).shape == (54, 3) and np.ptp(checkerboard(9, 6, 0.03)[:, 0]) == pytest.approx(0.24)
    for text, fragment in (
        ("fx: 1\nfy: 1\ncx: 0\n", "no key 'cy'"),
        ("fx: -1\nfy: 1\ncx: 0\ncy: 0\n", "focal lengths must be positive"),
        ("fx: 1\nfy: 1\ncx: 0\ncy: .nan\n", "key 'cy'"),
        ("fx: 1\nfy: 1\ncx: 0\ncy: 0\ndistortion: [1, 2, 3, 4, 5, 6]\n", "plumb_bob"),
        ("camera_matrix: {rows: 3, cols: 3, data: [1, 0, 0, 0, 1, 0, 0, 0, 1]}\ndistortion_model: rational_polynomial\n"
         "distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}\n", "has 8"),
        ("camera_matrix: {rows: 3, cols: 3, data: [1, 0, 0, 0, 1, 0, 0, 0, 1]}\ndistortion_model: equidistant\n",
         "'distortion_model'"),
        ("camera_matrix: {rows: 3, cols: 3, data: [1, 0.5, 0, 0, 1, 0, 0, 0, 1]}\n", "skew"),
        ("[1, 2]\n", "a mapping"),
    ):
        bad = tmp_path / "bad.yaml"
        bad.write_text(text)
        with pytest.raises(DataError, match=fragment):
            read_camera(bad)


def _origin_held_out(robot, result, truth, session) -> float:
    """RMS [m] of the tool-mounted frame's origin on new configurations, after a rigid fit."""
    new = robot.random_joint_positions(200, np.random.default_rng(99), 0.05)
    view = result.param.session(session) if result.param.sessions else None
    param, phi = (view.param, view.local(result.phi)) if view else (result.param, result.phi)
    predicted, true = predict_points(param, phi, new)[:, 0], truth.measure_poses(new)[0]
    fit = kabsch(predicted, true)
    return float(np.sqrt(np.mean(np.sum((predicted @ fit.rotation.T + fit.translation - true) ** 2, axis=1))))


def _points_reference(robot, models, truths, camera) -> float:
    """The same rows measuring the frame's origin in 3D with the pixel noise at the target's depth."""
    rng = np.random.default_rng(7)
    points = []
    for model, truth in zip(models, truths):
        positions = truth.measure_poses(model.joint_positions)[0]
        noise = NOISE * np.linalg.norm(positions, axis=1).mean() / camera.fx
        points.append(PositionMeasurements(model.joint_positions, (positions + rng.normal(0, noise, positions.shape))
                                           [:, None], noise, session=model.session))
    result = calibrate(robot, points)
    return _origin_held_out(robot, result, truths[0], models[0].session or None)


def _mahalanobis(result, error_of) -> float:
    """``e' C^-1 e`` of the 6-vector ``error_of(phi)``, its covariance propagated by central differences."""
    step, columns = 1e-7, []
    for i in range(result.param.size):
        delta = np.zeros(result.param.size)
        delta[i] = step
        columns.append((error_of(result.param.retract(result.phi, delta))
                        - error_of(result.param.retract(result.phi, -delta))) / (2 * step))
    jacobian = np.column_stack(columns)
    e = error_of(result.phi)
    return float(e @ np.linalg.solve(jacobian @ result.covariance @ jacobian.T, e))


@pytest.mark.parametrize("name, tool", ARMS)
def test_b_two_fixed_cameras(robots, name, tool):
    robot = robots(name, tool)
    rng = np.random.default_rng(3)
    layout = marker_body(rng)
    truths = fixed_camera_truths(perturbed_truth(robot, rng), 2, rng, layout)
    models = simulate_fixed_cameras(truths, layout, CELL_CAMERA, 40, NOISE, rng)
    result = calibrate(robot, models)
    assert result.converged and result.scale_observable and 0.7 < result.noise < 1.3
    reference = _points_reference(robot, models, truths, CELL_CAMERA)
    for k in (1, 2):
        assert _origin_held_out(robot, result, truths[k - 1], f"cam{k}") < 2 * reference
    true = truths[1].base * truths[0].base.inverse()

    def relative(phi):
        one, two = (result.param.session(f"cam{k}") for k in (1, 2))
        placed = two.param.base_placement(two.local(phi)) * one.param.base_placement(one.local(phi)).inverse()
        return pin.log6(true.inverse() * placed).vector

    assert _mahalanobis(result, relative) < CHI2_6


@pytest.mark.parametrize("name, tool", ARMS)
def test_c_wrist_camera_over_a_checkerboard(robots, name, tool):
    robot = robots(name, tool)
    rng = np.random.default_rng(3)
    truth = board_truth(perturbed_truth(robot, rng), rng)
    model = simulate_wrist_camera(truth, checkerboard(9, 6, 0.03), WRIST_CAMERA, 40, NOISE, rng)
    start = model.start_poses()  # PnP per image: the camera in the board frame
    true_positions = truth.measure_poses(model.joint_positions)[0]
    assert np.abs(start.frame_positions[:, 0] - true_positions).max() < 5e-3
    result = calibrate(robot, model)
    assert result.converged and result.scale_observable and 0.7 < result.noise < 1.3
    assert _origin_held_out(robot, result, truth, None) < 2 * _points_reference(robot, [model], [truth], WRIST_CAMERA)
    new = robot.random_joint_positions(3, np.random.default_rng(5), 0.05)
    positions, rotations = truth.measure_poses(new)
    for q, position, rotation in zip(new, positions, rotations):
        probe = replace(model, joint_positions=q[None], pixels=model.pixels[:1])

        def camera_over_board(phi, probe=probe, true=pin.SE3(rotation, position)):
            p, r = probe._probe.predict_frames(result.param, phi)
            return pin.log6(true.inverse() * pin.SE3(r[0, 0], p[0, 0])).vector

        assert _mahalanobis(result, camera_over_board) < CHI2_6


def test_image_rows_on_the_command_line(capsys, tmp_path):
    """simulate writes the rows, the camera_info YAML and the target; calibrate reads them back; errors name them."""
    from test_campaign_cli import assert_refused, calibrate, run

    data = tmp_path / "wrist.csv"
    code, out, err = run(capsys, "simulate", "panda", "--out", data, "--no-collision-check", "--instrument",
                         "wrist-camera", "--n", "30", "--seed", "4")
    assert code == 0, err
    options = out.splitlines()[-1].split(f"--data {data}:")[1]
    assert read_camera(tmp_path / "wrist.camera.yaml") == WRIST_CAMERA and "mount=wrist" in options
    code, report, out, err = calibrate(capsys, tmp_path, "panda", "--data", f"{data}:{options}", "--figures",
                                       tmp_path / "figures", "--cv", "3", "--robust", "huber")
    assert code == 0, err
    assert report["validation"]["folds"] == 3 and report["validation"]["rms_calibrated"] < 5e-4
    assert report["robust_threshold"] > 0 and len(report["outliers"]) <= 2
    (images,) = report["observations"]
    assert images["unit"] == "px" and images["count"] == 30 * 54 and 0.25 < images["rms_after"] < 0.35
    assert "0.3 px per coordinate" in out or "px per coordinate" in out
    assert (tmp_path / "figures" / "12_observation_residuals.png").exists()
    for fragments, suffix in (
        (["need their target and the camera"], ""),
        (["no key 'cy'"], ":camera={bad},board=9x6x0.03"),
        (["board '9x6'", "COLUMNSxROWSxSQUARE"], ":camera={camera},board=9x6"),
        (["54 image points per row", "the target has 20"], ":camera={camera},board=5x4x0.03"),
        (["mount must be fixed or wrist"], ":camera={camera},board=9x6x0.03,mount=hand"),
        (["px must be a positive number of pixels"], ":camera={camera},board=9x6x0.03,px=0"),
        (["not both"], ":camera={camera},board=9x6x0.03,target={target}"),
        (["line 1", "x,y,z"], ":camera={camera},target={bad}"),
    ):
        bad = tmp_path / "bad.yaml"
        bad.write_text("fx: 1\nfy: 1\ncx: 0\n")
        text = suffix.format(bad=bad, camera=tmp_path / "wrist.camera.yaml", target=tmp_path / "wrist.camera.yaml")
        assert_refused(capsys, tmp_path, fragments, "panda", "--data", f"{data}{text}")
