"""TIAGo calibrated from real motion-capture data (3 markers on the hand), judged by cross-validation.

Data: data/tiago.csv (FIGAROH examples, Apache-2.0): torso lift + 7-DOF arm,
34 rows, Qualisys motion capture.

Run: .venv/bin/python examples/tiago_motion_capture.py [DATA_DIR]
"""

import sys
from pathlib import Path

import pincal
from pincal.measurements.from_table import model_from_table
from pincal.fit.validation import cross_validate

DATA = Path(__file__).resolve().parents[1] / "data"  # shipped with the repository (data/README.md)


def main(data_dir: Path) -> None:
    robot = pincal.load_robot("tiago", tool_frame="wrist_ft_tool_link")
    table = pincal.read_measurements(data_dir / "tiago.csv", robot.joint_names)
    measurements = model_from_table(table, sigma=1e-3)  # motion capture: about a millimetre

    result = pincal.calibrate(robot, measurements)
    print(f"{table.n_rows} rows, {table.n_markers} markers, {result.identifiability.n_identifiable} identifiable")
    print(f"fitted rows: {result.rms_before * 1e3:.2f} mm -> {result.rms_after * 1e3:.2f} mm RMS")
    validation = cross_validate(robot, measurements, folds=5)
    print(f"5-fold held-out: {validation.rms_nominal * 1e3:.2f} mm -> {validation.rms_calibrated * 1e3:.2f} mm RMS")
    print("not identifiable:", ", ".join(u.name for u in result.identifiability.unidentifiable))


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else DATA)
