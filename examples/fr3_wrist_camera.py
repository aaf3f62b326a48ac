"""Franka Research 3 calibrated from real wrist-camera poses of a checkerboard.

Data: data/fr3.csv (PhilNad/robot-arm-kinematic-calibration, MIT): 114 camera
poses in the board frame. The FR3 shares the Panda's geometry, so the Panda model is used;
the camera's placement on the flange (panda_link8) and the board are estimated.

Run: .venv/bin/python examples/fr3_wrist_camera.py [DATA_DIR]
"""

import sys
from pathlib import Path

import numpy as np

import pincal
from pincal.measurements.from_table import model_from_table
from pincal.fit.validation import cross_validate

DATA = Path(__file__).resolve().parents[1] / "data"  # shipped with the repository (data/README.md)


def main(data_dir: Path) -> None:
    robot = pincal.load_robot("panda", tool_frame="panda_link8")
    table = pincal.read_measurements(data_dir / "fr3.csv", robot.joint_names)
    poses = model_from_table(table, sigma=1e-3, lever=0.1)  # one radian weighs like 0.1 m

    result = pincal.calibrate(robot, poses)
    camera = result.tool_placement
    print(f"{table.n_rows} poses, {result.identifiability.n_identifiable} identifiable parameters")
    print(f"position: {result.rms_before * 1e3:.2f} mm -> {result.rms_after * 1e3:.2f} mm RMS")
    before, after = result.orientation_rms(result.stages[0].solver.phi), result.orientation_rms()
    print(f"orientation: {before * 1e3:.1f} mrad -> {after * 1e3:.1f} mrad RMS")
    print(f"camera in panda_link8: {np.round(camera.translation * 1e3, 1)} mm")
    validation = cross_validate(robot, poses, folds=5)
    print(f"5-fold held-out: {validation.rms_nominal * 1e3:.2f} mm -> {validation.rms_calibrated * 1e3:.2f} mm RMS")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else DATA)
