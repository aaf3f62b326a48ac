"""A camera's intrinsics as parameters: their Jacobian, where they start, what a camera file says, and recovery.

The image model's Jacobian with the intrinsics free (plumb_bob and rational)
against central differences; the prior block's; OpenCV's rational model;
the prior's widths; and on simulated truths (ur10, panda; a wrist camera
over a board, and two fixed cameras watching a board on the tool, each its
own session and camera block) the intrinsics recovered from OpenCV's start
within their stated uncertainty (chi-square over the block, 99.9 %).
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pinocchio as pin
import pytest

from test_images import NOISE  # noqa: F401  (the suite's pixel noise, for the other image tests)
from test_measurement_kinds import assert_jacobian, generic_phi
from pincal.campaigns.cameras import WRIST_CAMERA, board_campaign, looking_at
from pincal.campaigns.simulate import perturbed_truth
from pincal.errors import DataError
from pincal.fit.calibration import calibrate
from pincal.io.boards import parse_board
from pincal.measurements.camera import CameraModel, intrinsics_jacobian, project
from pincal.measurements.from_table import ReadOptions
from pincal.measurements.image import ImagePoints
from pincal.measurements.intrinsics import IntrinsicsPrior, calibrate_camera, intrinsics_priors, prior_sigmas
from pincal.model.parametrisation import parametrise
from pincal.fit.result import predict_points
from pincal.report.observations import observations_section

ARMS = [("ur10", "tool0"), ("panda", "panda_link8")]
#: chi-square, 99.9 %, for the 9 plumb_bob intrinsics.
CHI2_9 = 27.88
RATIONAL_CAMERA = CameraModel(700.0, 705.0, 330.0, 250.0, (0.1, -0.05, 1e-3, -2e-3, 0.02, 0.05, 0.01, -0.02), 640, 512)


def test_rational_projection_matches_opencv_and_its_intrinsics_derivatives():
    rng = np.random.default_rng(0)
    points = np.column_stack([rng.uniform(-0.4, 0.4, (300, 2)), rng.uniform(0.5, 2.0, 300)])
    camera = RATIONAL_CAMERA
    theirs, _ = cv2.projectPoints(points, np.zeros(3), np.zeros(3), camera.matrix, np.array(camera.distortion))
    np.testing.assert_allclose(camera.project(points), theirs.reshape(-1, 2), rtol=0, atol=1e-9)
    for c in (camera, WRIST_CAMERA):
        values, jacobian = c.intrinsics, intrinsics_jacobian(c.intrinsics, points)
        for i in range(len(values)):
            h = 1e-6 * max(abs(values[i]), 1.0)
            step = np.zeros(len(values))
            step[i] = h
            numeric = (project(values + step, points)[0] - project(values - step, points)[0]) / (2 * h)
            np.testing.assert_allclose(jacobian[..., i], numeric, rtol=1e-7, atol=1e-7 * np.abs(numeric).max())


@pytest.mark.parametrize("name, tool", ARMS)
@pytest.mark.parametrize("mount", ["fixed", "wrist"])
@pytest.mark.parametrize("camera", [WRIST_CAMERA, RATIONAL_CAMERA], ids=["plumb_bob", "rational"])
def test_image_jacobian_with_the_intrinsics(robots, name, tool, mount, camera):
    robot = robots(name, tool)
    rng = np.random.default_rng(4)
    param = parametrise(robot, 0, "pose", (), 1, intrinsics=tuple(zip(camera.names, camera.intrinsics)))
    phi = generic_phi(param, rng)
    phi[param.camera_slice] = camera.intrinsics * (1.0 + rng.normal(0.0, 1e-3, len(camera.names)))
    board = parse_board("5x4x0.04").layout()
    q = robot.random_joint_positions(1, rng, 0.2) + rng.uniform(-0.1, 0.1, (6, len(robot.chain)))
    probe = ImagePoints(q, np.zeros((6, len(board), 2)), board, camera, mount, 0.3, intrinsics="free")
    p, r = probe._probe.predict_frames(param, param.with_base_and_tool(phi, pin.SE3.Identity(),
                                                                       param.tool_placement(phi)))
    frame = pin.SE3(r[0, 0], p[0, 0])  # the board (fixed) or the camera (wrist) in the root frame at row 0
    if mount == "fixed":
        base = looking_at(frame.translation + np.array([0.3, 0.2, 0.6]), frame.translation).inverse()
    else:
        base = (frame * pin.SE3(pin.exp3(rng.normal(0, 0.2, 3)), np.array([0.02, -0.01, 0.5]))).inverse()
    phi = param.with_base_and_tool(phi, base, param.tool_placement(phi))
    pixels = probe.predict(param, phi) + rng.normal(0.0, 2.0, (6, len(board), 2))
    pixels[2, 5] = np.nan
    model = replace(probe, pixels=pixels)
    jacobian = assert_jacobian(model, param, phi)
    assert jacobian[:, param.camera_slice].any(axis=0).all()  # every intrinsic moves some pixel
    fixed = replace(model, intrinsics="fixed")  # the camera as given: no column on the block
    assert not fixed.linearize(param, phi)[1][:, param.camera_slice].any()
    prior = IntrinsicsPrior("", camera.intrinsics, prior_sigmas(camera, 1.0))
    assert_jacobian(prior, param, phi)


def test_prior_widths_move_no_image_point_more_than_stated():
    for camera in (WRIST_CAMERA, RATIONAL_CAMERA):
        sigmas = prior_sigmas(camera, 0.7)
        u, v = np.meshgrid(np.linspace(-0.5, camera.width - 0.5, 9), np.linspace(-0.5, camera.height - 0.5, 9))
        rays = np.column_stack([(u.ravel() - camera.cx) / camera.fx, (v.ravel() - camera.cy) / camera.fy,
                                np.ones(u.size)])
        moves = np.abs(intrinsics_jacobian(camera.intrinsics, rays) * sigmas).max(axis=(0, 1))
        np.testing.assert_allclose(moves, 0.7, rtol=1e-5)  # each at its width moves the worst point by 0.7 px
        assert sigmas[2] == sigmas[3] == pytest.approx(0.7)  # the principal point: 0.7 px itself
    model = ImagePoints(np.zeros((2, 7)), np.zeros((2, 4, 2)), np.zeros((4, 3)), WRIST_CAMERA, intrinsics="prior",
                        prior_px=0.7, session="cam")
    (prior,) = intrinsics_priors([model, replace(model, intrinsics="free"), model])
    assert prior.session == "cam" and np.array_equal(prior.values, WRIST_CAMERA.intrinsics)


def test_the_start_needs_a_planar_target_views_and_a_camera_file_for_what_it_holds():
    board = parse_board("5x4x0.04").layout()
    with pytest.raises(DataError, match="planar target"):
        calibrate_camera(board + np.array([0, 0, 1.0]) * np.arange(20)[:, None] * 1e-3, np.zeros((5, 20, 2)), 640,
                         480)
    with pytest.raises(DataError, match="seen in 0 images"):
        calibrate_camera(board, np.full((5, 20, 2), np.nan), 640, 480)
    for mode in ("fixed", "prior"):
        with pytest.raises(DataError, match=f"intrinsics={mode} needs the camera file"):
            ReadOptions(1e-3, intrinsics=mode)
    with pytest.raises(DataError, match="intrinsics must be"):
        ReadOptions(1e-3, camera=WRIST_CAMERA, intrinsics="loose")


def _recovered(result, camera: CameraModel, session: str | None = None) -> tuple[float, np.ndarray]:
    """Mahalanobis distance of the estimated intrinsics to the truth, and their errors over their std."""
    view = result.param.session(session) if session else None
    indices = view.indices[view.param.camera_slice] if view else np.arange(result.param.size)[result.param.camera_slice]
    error = result.phi[indices] - camera.intrinsics
    covariance = result.covariance[np.ix_(indices, indices)]
    return float(error @ np.linalg.solve(covariance, error)), error / np.sqrt(np.diag(covariance))


@pytest.mark.parametrize("name, tool", ARMS)
def test_a_wrist_camera_s_intrinsics_are_recovered_from_opencv_s_start(robots, name, tool):
    robot = robots(name, tool)
    rng = np.random.default_rng(11)
    board = parse_board("9x6x0.03")
    ((model, truth),) = board_campaign(perturbed_truth(robot, rng), "wrist-camera", 30, 0.05, rng, 1, board)
    start = calibrate_camera(model.layout, model.pixels, model.camera.width, model.camera.height)
    assert start.views == 30 and 0.03 < start.rms < 0.08
    result = calibrate(robot, replace(model, camera=start.camera, intrinsics="free", sigma=0.05))
    assert result.converged and 0.7 < result.noise < 1.3
    assert result.param.names[result.param.camera_slice] == tuple(f"camera.{k}" for k in WRIST_CAMERA.names)
    assert result.identifiability.identified[result.param.camera_slice].all()
    distance, z = _recovered(result, WRIST_CAMERA)
    assert distance < CHI2_9, (distance, z)
    # Held to a camera file 0.5 px off (its prior: 1 px at the edge), the fit goes where the images say.
    off = WRIST_CAMERA.with_intrinsics(WRIST_CAMERA.intrinsics + np.array([0.9, 0.9, 0.5, -0.5, 0, 0, 0, 0, 0]))
    held = calibrate(robot, replace(model, camera=off, intrinsics="prior", sigma=0.05))
    moved = held.param.intrinsics(held.phi) - result.param.intrinsics(result.phi)
    assert np.all(np.abs(moved[:4]) < 0.3 * result.std[result.param.camera_slice][:4]), moved
    # As given, the file's error hides in the camera's pose (the pixels barely show it): held, it does not.
    fixed = calibrate(robot, replace(model, camera=off, intrinsics="fixed", sigma=0.05))
    (as_given,), (as_held,) = observations_section(fixed), observations_section(held)
    assert as_given["rms_after"] < 1.2 * as_held["rms_after"]
    new = robot.random_joint_positions(50, np.random.default_rng(2), 0.05)
    true = truth.measure_poses(new)[0]
    off_by = [np.sqrt(np.mean(np.sum((predict_points(r.param, r.phi, new)[:, 0] - true) ** 2, axis=1)))
              for r in (fixed, held, result)]
    assert off_by[1] < 0.2 * off_by[0] and off_by[1] < 1.5 * off_by[2], off_by


def test_two_fixed_cameras_on_a_board_on_the_tool_each_their_own_intrinsics(robots):
    robot = robots("panda", "panda_link8")
    rng = np.random.default_rng(5)
    pairs = board_campaign(perturbed_truth(robot, rng), "tool-board", 30, 0.05, rng, 2)
    cameras = (pairs[0][0].camera, pairs[0][0].camera.with_intrinsics(pairs[0][0].camera.intrinsics
                                                                     + np.array([40, 40, -20, 15, 0.02, 0, 0, 0, 0])))
    models = []
    for (model, truth), camera in zip(pairs, cameras):  # the second camera is another one: its own pixels
        positions, rotations = truth.measure_poses(model.joint_positions)  # the board in the camera frame
        points = np.einsum("nab,jb->nja", rotations, model.layout) + positions[:, None]
        pixels = camera.project(points) + rng.normal(0.0, 0.05, model.pixels.shape)
        start = calibrate_camera(model.layout, pixels, camera.width, camera.height).camera
        models.append(replace(model, pixels=pixels, camera=start, intrinsics="free", sigma=0.05))
    result = calibrate(robot, models)
    assert result.converged and 0.7 < result.noise < 1.3
    names = result.param.names
    for k, camera in enumerate(cameras, start=1):
        assert f"session.cam{k}.camera.fx" in names
        distance, z = _recovered(result, camera, f"cam{k}")
        assert distance < CHI2_9, (k, distance, z)
