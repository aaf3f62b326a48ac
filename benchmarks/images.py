"""Cameras from rendered images: detection, intrinsics and pose against the truth, and against OpenCV's two steps.

For each arm (ur10, panda) and mounting (a wrist camera over a 9x6x0.03
checkerboard: eye-in-hand; a fixed camera watching an 8x5x0.03 one on the
tool: eye-to-hand), a perturbed truth, N views chosen by inverse kinematics
and rendered (the truth's camera with its distortion, blur 0.7 px, noise 2
grey levels), and the board detected in them (OpenCV). Then:

* detection: RMS of the detected corners' distance to the true projections [px];
* pincal given the true intrinsics (``intrinsics=fixed``) on those corners;
* pincal with the intrinsics estimated (``free``, started by cv2.calibrateCamera);
* OpenCV's two-step route on the same corners: cv2.calibrateCamera, then
  cv2.calibrateHandEye (Tsai, Park, Horaud, Andreff, Daniilidis) with the
  tool poses of the nominal kinematics, the board (eye-in-hand) or the
  camera (eye-to-hand) placed by the mean over the views.

Pose: the measured frame in the measurement frame (the camera in the board
frame, eye-in-hand; the board in the camera frame, eye-to-hand) at 100 new
views of the same kind, RMS of the position error [um] and of the rotation
angle [mrad]. Intrinsics: error [px] and error over pincal's standard
deviation, beside calibrateCamera's error.

    .venv/bin/python benchmarks/images.py [--views 45] [--seeds 1] [--arms panda] [--mounts wrist fixed]
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from pincal.campaigns.cameras import (  # noqa: E402
    board_campaign, board_outline, simulate_tool_board, simulate_wrist_camera,
)
from pincal.campaigns.image_campaign import render_campaign  # noqa: E402
from pincal.campaigns.simulate import perturbed_truth  # noqa: E402
from pincal.fit.calibration import calibrate  # noqa: E402
from pincal.io.board_detection import detect_board  # noqa: E402
from pincal.io.boards import parse_board  # noqa: E402
from pincal.measurements import unmeasured  # noqa: E402
from pincal.measurements.intrinsics import calibrate_camera  # noqa: E402
from pincal.model.kinematics import chain_state  # noqa: E402
from pincal.model.robot import load_robot  # noqa: E402

ARMS = {"ur10": "tool0", "panda": "panda_link8"}
BOARDS = {"wrist": "9x6x0.03", "fixed": "8x5x0.03"}
METHODS = {"Tsai": cv2.CALIB_HAND_EYE_TSAI, "Park": cv2.CALIB_HAND_EYE_PARK, "Horaud": cv2.CALIB_HAND_EYE_HORAUD,
           "Andreff": cv2.CALIB_HAND_EYE_ANDREFF, "Daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS}


def reprojection(camera_intrinsics: np.ndarray, predicted: list[pin.SE3], layout: np.ndarray, mount: str,
                 true_pixels: np.ndarray) -> float:
    """RMS [px] of the board's corners projected at the predicted poses, against their true projections."""
    from pincal.measurements.camera import project

    boards = [p.inverse() if mount == "wrist" else p for p in predicted]  # the board in the camera frame
    points = np.array([layout @ b.rotation.T + b.translation for b in boards])
    return float(np.sqrt(np.mean(np.sum((project(camera_intrinsics, points)[0] - true_pixels) ** 2, axis=-1))))


def pose_errors(predicted: list[pin.SE3], true: list[pin.SE3]) -> tuple[float, float]:
    """RMS position error [m] and rotation angle [rad] of predicted poses."""
    moves = [p.inverse() * t for p, t in zip(predicted, true)]
    return (float(np.sqrt(np.mean([np.sum(m.translation ** 2) for m in moves]))),
            float(np.sqrt(np.mean([np.linalg.norm(pin.log3(m.rotation)) ** 2 for m in moves]))))


def predicted_std(result, q: np.ndarray) -> tuple[float, float]:
    """RMS over ``q`` of the predicted standard deviation of the pose's position [m] and rotation [rad].

    The covariance of the fit carried to the poses by central differences (the result's own uncertainty).
    """
    free = np.flatnonzero(result.identifiability.identified)
    reference = pincal_poses(result, q)
    columns = []
    for i in free:
        step = np.zeros(result.param.size)
        step[i] = 1e-7
        plus = pincal_poses(replace(result, phi=result.param.retract(result.phi, step)), q)
        minus = pincal_poses(replace(result, phi=result.param.retract(result.phi, -step)), q)
        columns.append([(pin.log6(r.inverse() * a).vector - pin.log6(r.inverse() * b).vector) / 2e-7
                        for r, a, b in zip(reference, plus, minus)])
    jacobian = np.transpose(np.array(columns), (1, 2, 0))  # (views, 6, free)
    covariance = result.covariance[np.ix_(free, free)]
    per_view = np.einsum("vaf,fg,vbg->vab", jacobian, covariance, jacobian)
    position = np.sqrt(np.mean(np.trace(per_view[:, :3, :3], axis1=1, axis2=2)))
    rotation = np.sqrt(np.mean(np.trace(per_view[:, 3:, 3:], axis1=1, axis2=2)))
    return float(position), float(rotation)


def pincal_poses(result, q: np.ndarray) -> list[pin.SE3]:
    """The measured frame in the measurement frame at ``q``, as calibrated."""
    positions, rotations = unmeasured("pose", q).predict_frames(result.param, result.phi)
    return [pin.SE3(r[0], p[0]) for p, r in zip(positions, rotations)]


def true_poses(truth, q: np.ndarray) -> list[pin.SE3]:
    positions, rotations = truth.measure_poses(q)
    return [pin.SE3(r, p) for p, r in zip(positions, rotations)]


def nominal_tool(robot, q: np.ndarray) -> list[pin.SE3]:
    """The tool frame in the URDF root frame on the nominal kinematics."""
    state = chain_state(robot, robot.nominal_placements(), q)
    tool = robot.tool_in_last_joint
    return [pin.SE3(r, t) * tool for r, t in zip(state.rotations[:, -1], state.translations[:, -1])]


def mean_pose(poses: list[pin.SE3]) -> pin.SE3:
    """The chordal mean of rotations and the mean of translations."""
    u, _, vt = np.linalg.svd(sum(p.rotation for p in poses))
    rotation = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
    return pin.SE3(rotation, np.mean([p.translation for p in poses], axis=0))


def opencv_route(robot, model, pixels, mount: str, new_q: np.ndarray):
    """calibrateCamera then calibrateHandEye per method: (intrinsics, {method: predicted poses at new_q})."""
    seen = np.all(np.isfinite(pixels), axis=2).all(axis=1)
    objects = [model.layout.astype(np.float32)] * int(seen.sum())
    images = [p.astype(np.float32) for p in pixels[seen]]
    width, height = model.camera.width, model.camera.height
    _, matrix, distortion, rvecs, tvecs = cv2.calibrateCamera(objects, images, (width, height), None, None)
    board_in_camera = [pin.SE3(pin.exp3(r.reshape(3)), t.reshape(3)) for r, t in zip(rvecs, tvecs)]
    tools = nominal_tool(robot, model.joint_positions[seen])
    moving = tools if mount == "wrist" else [t.inverse() for t in tools]  # eye-to-hand: base in gripper
    out = {}
    for name, method in METHODS.items():
        rotation, translation = cv2.calibrateHandEye([m.rotation for m in moving], [m.translation for m in moving],
                                                     [b.rotation for b in board_in_camera],
                                                     [b.translation for b in board_in_camera], method=method)
        x = pin.SE3(rotation, translation.reshape(3))  # camera in tool (wrist) or camera in root (fixed)
        new_tools = nominal_tool(robot, new_q)
        if mount == "wrist":
            board = mean_pose([t * x * b for t, b in zip(tools, board_in_camera)])  # the board in the root frame
            out[name] = [board.inverse() * t * x for t in new_tools]
        else:
            on_tool = mean_pose([t.inverse() * x * b for t, b in zip(tools, board_in_camera)])  # board in tool
            out[name] = [x.inverse() * t * on_tool for t in new_tools]
    intrinsics = np.array([matrix[0, 0], matrix[1, 1], matrix[0, 2], matrix[1, 2], *distortion.reshape(-1)[:5]])
    return intrinsics, out


def run(name: str, mount: str, views: int, seed: int) -> None:
    robot = load_robot(name, ARMS[name])
    board = parse_board(BOARDS[mount])
    rng = np.random.default_rng(seed)
    instrument = "wrist-camera" if mount == "wrist" else "tool-board"
    (model, truth), = board_campaign(perturbed_truth(robot, rng), instrument, views, 0.0, rng, 1, board)
    camera = model.camera
    start = time.perf_counter()
    images = render_campaign(truth, model, board, rng)
    detections = [detect_board(board, image) for image in images.images]
    seconds = time.perf_counter() - start
    pixels = np.array([d.pixels if d.usable else np.full_like(d.pixels, np.nan) for d in detections])
    errors = (pixels - images.true_pixels)[np.isfinite(pixels[..., 0])]
    detection_rms = float(np.sqrt(np.mean(np.sum(errors ** 2, axis=-1))))
    found = replace(model, pixels=pixels, sigma=0.05)
    simulate = simulate_wrist_camera if mount == "wrist" else simulate_tool_board
    new = simulate(truth, board.layout(), camera, 100, 0.0, np.random.default_rng(seed + 1000),
                   outline=board_outline(board)).joint_positions
    true = true_poses(truth, new)
    true_pixels = np.array([camera.project(board.layout() @ (t.inverse() if mount == "wrist" else t).rotation.T
                                           + (t.inverse() if mount == "wrist" else t).translation) for t in true])
    given = calibrate(robot, replace(found, intrinsics="fixed"))
    start_camera = calibrate_camera(board.layout(), pixels, camera.width, camera.height).camera
    estimated = calibrate(robot, replace(found, camera=start_camera, intrinsics="free"))
    off = camera.with_intrinsics(camera.intrinsics + np.array([1e-3 * camera.fx, 1e-3 * camera.fy, 0.5, -0.5, 2e-3,
                                                                0, 0, 0, 0]))  # a camera file a little off
    file_fixed = calibrate(robot, replace(found, camera=off, intrinsics="fixed"))
    file_prior = calibrate(robot, replace(found, camera=off, intrinsics="prior"))
    cv_intrinsics, cv_poses = opencv_route(robot, model, pixels, mount, new)
    values = estimated.param.intrinsics(estimated.phi)
    truth_k = camera.intrinsics
    std = estimated.std[estimated.param.camera_slice]
    print(f"\n{name}, {'eye-in-hand (wrist camera)' if mount == 'wrist' else 'eye-to-hand (fixed camera)'}, "
          f"{views} views, seed {seed}: {sum(d.usable for d in detections)} detected, corners {detection_rms:.3f} px "
          f"RMS off the true projections (render and detect {seconds:.0f} s)")
    print(f"  {'route':34s} {'position [um]':>14s} {'rotation [mrad]':>16s} {'corners [px]':>13s}  "
          "predicted std [um, mrad]")
    rows = [("pincal, true intrinsics", given), ("pincal, intrinsics estimated", estimated),
            ("pincal, file 0.5 px off, fixed", file_fixed), ("pincal, file 0.5 px off, prior", file_prior)]
    figures = {}
    for label, result in rows:
        poses = pincal_poses(result, new)
        figures[label] = pose_errors(poses, true)
        k = result.problem.measurements[0].camera_intrinsics(result.param, result.phi)
        std_position, std_rotation = predicted_std(result, new)
        print(f"  {label:34s} {figures[label][0] * 1e6:14.1f} {figures[label][1] * 1e3:16.4f} "
              f"{reprojection(k, poses, board.layout(), mount, true_pixels):13.4f}  {std_position * 1e6:.1f}, "
              f"{std_rotation * 1e3:.4f}")
    for method, poses in cv_poses.items():
        position, rotation = pose_errors(poses, true)
        print(f"  {'OpenCV calibrateCamera + ' + method:34s} {position * 1e6:14.1f} {rotation * 1e3:16.4f} "
              f"{reprojection(cv_intrinsics, poses, board.layout(), mount, true_pixels):13.4f}")
    ratio = figures["pincal, intrinsics estimated"][0] / figures["pincal, true intrinsics"][0]
    print(f"  estimated / true intrinsics: position {ratio:.3f}, rotation "
          f"{figures['pincal, intrinsics estimated'][1] / figures['pincal, true intrinsics'][1]:.3f}")
    print(f"  {'intrinsic':10s} {'truth':>10s} {'pincal':>12s} {'std':>8s} {'err/std':>8s} {'calibrateCamera':>16s}")
    for k, label in enumerate(camera.names):
        cv_error = f"{cv_intrinsics[k] - truth_k[k]:+16.4f}" if k < 4 else ""
        print(f"  {label:10s} {truth_k[k]:10.4f} {values[k] - truth_k[k]:+12.4f} {std[k]:8.4f} "
              f"{(values[k] - truth_k[k]) / std[k]:+8.2f} {cv_error}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--views", type=int, default=45)
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--arms", nargs="+", default=list(ARMS))
    parser.add_argument("--mounts", nargs="+", default=["wrist", "fixed"])
    args = parser.parse_args()
    print(f"load: {os.getloadavg()[0]:.2f} (1 min average)")
    for seed in range(args.seeds):
        for arm in args.arms:
            for mount in args.mounts:
                run(arm, mount, args.views, seed)
