"""A wrist camera calibrated from its images: intrinsics, hand-eye and the arm's kinematics in one fit.

What a user has: a folder of images a camera on the Panda's flange took of a
9x6 checkerboard (30 mm squares) lying in the cell, and the joint readings
at each shot (a CSV with an ``image`` column). Here the images are rendered
from a simulated truth (the camera's distortion, blur and noise; two with
half the board hidden), so that the result can be held to it. Then, as
``pincal calibrate --data shots.csv:board=9x6x0.03,mount=wrist`` does: the
board is found in every image (OpenCV), the intrinsics start from OpenCV's
``calibrateCamera`` on those corners, and the fit refines them with the
camera's place on the flange, the board's place and the kinematics.

Run: .venv/bin/python examples/wrist_camera_images.py [OUT_DIR]
"""

import sys
import tempfile
from pathlib import Path

import numpy as np

import pincal
from pincal.campaigns.image_campaign import image_names, image_table_bytes, png_bytes, rendered_campaign
from pincal.io.boards import parse_board
from pincal.measurements.camera_file import camera_info_bytes
from pincal.measurements.data_files import load_campaign, parse_data_argument
from pincal.report.cameras import calibrated_cameras
from pincal.report.observations import observations_section


def take_pictures(robot, folder: Path) -> tuple:
    """The simulated shots: 16 images in folder/shots, their joints in folder/shots.csv; the truth's camera."""
    rng = np.random.default_rng(4)
    truth = pincal.perturbed_truth(robot, rng)
    ((model, campaign),) = rendered_campaign(truth, "wrist-camera", 16, rng, 1, parse_board("9x6x0.03"), occluded=2)
    (folder / "shots").mkdir()
    names = image_names(model.n_rows)
    for name, image in zip(names, campaign.images):
        (folder / "shots" / name).write_bytes(png_bytes(image))
    (folder / "shots.csv").write_bytes(image_table_bytes(robot.joint_names, [model], [f"shots/{n}" for n in names]))
    return model.camera, campaign


def main(folder: Path) -> None:
    robot = pincal.load_robot("panda", tool_frame="panda_link8")
    true_camera, campaign = take_pictures(robot, folder)

    data = parse_data_argument(f"{folder / 'shots.csv'}:board=9x6x0.03,mount=wrist", 1e-5, 0.1, "frame-in-instrument")
    read = load_campaign(robot, [data])
    for warning in read.warnings:
        print(f"warning: {warning}")
    (found,) = read.images
    (shots,) = read.models
    detected = np.isfinite(shots.pixels[..., 0])
    error = shots.pixels[detected] - campaign.true_pixels[detected]
    print(f"{found.used} of {found.images} images show the board; corners {np.sqrt(np.mean(np.sum(error**2, 1))):.3f} "
          "px RMS from where the true camera projects them")

    result = pincal.calibrate(robot, shots)
    camera = calibrated_cameras(result)[shots.session]
    std = result.std[result.param.camera_slice]
    start = shots.start.camera
    (residuals,) = observations_section(result)
    print(f"residuals {residuals['rms_after']:.3f} px per coordinate; camera [px]  truth  calibrateCamera  "
          "pincal (std)")
    for k, name in enumerate(("fx", "fy", "cx", "cy")):
        print(f"  {name:>40s}  {true_camera.intrinsics[k]:7.3f}  {start.intrinsics[k]:15.3f}  "
              f"{camera.intrinsics[k]:7.3f} ({std[k]:.3f})")
    hand_eye = result.tool_placement
    print(f"camera on the flange: {np.round(hand_eye.translation * 1e3, 2)} mm")
    print(f"position error of the camera's pose, nominal -> calibrated: {result.rms_before * 1e3:.3f} -> "
          f"{result.rms_after * 1e3:.4f} mm RMS (the pixels carried to the board's depth)")
    (folder / "wrist_camera.yaml").write_bytes(camera_info_bytes(camera))
    print(f"wrote the camera as ROS camera_info: {folder / 'wrist_camera.yaml'}")


if __name__ == "__main__":
    if len(sys.argv) > 1:
        main(Path(sys.argv[1]))
    else:
        with tempfile.TemporaryDirectory() as scratch:
            main(Path(scratch))
