"""pincal against a finite-difference Levenberg-Marquardt fit (6 error parameters per joint), 1,000 UR5 rows.

pincal is timed as a whole process (`pincal calibrate` on a CSV, imports and
file writing included); the baseline in process (its fit alone). Accuracy:
RMS error on 500 new configurations against the simulated truth. Run by hand:

    .venv/bin/python benchmarks/vs_fd_baseline.py [--rows 1000]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import pincal  # noqa: E402
from fd_baseline import fit_baseline  # noqa: E402
from pincal.io.measurements_csv import write_measurements  # noqa: E402
from pincal.measurements import PositionMeasurements  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    robot = pincal.load_robot("ur5")
    rng = np.random.default_rng(args.seed)
    truth = pincal.perturbed_truth(robot, rng)
    data = pincal.simulate_campaign(truth, args.rows, 20e-6, rng)
    new = robot.random_joint_positions(500, rng, 0.05)
    reference = truth.measure(new)

    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "data.csv"
        write_measurements(csv, robot.joint_names, data.joint_positions, data.points)
        command = [str(Path(sys.executable).parent / "pincal"), "calibrate", "ur5", "--data", str(csv), "--noise", "2e-5",
                   "--out", str(Path(tmp) / "cal.urdf"), "--report", str(Path(tmp) / "r.json"), "--quiet"]
        start = time.perf_counter()
        subprocess.run(command, check=True)
        pincal_seconds = time.perf_counter() - start
        report = json.loads((Path(tmp) / "r.json").read_text())
        calibrated = pincal.load_robot(str(Path(tmp) / "cal.urdf"), "tool0")
    base = np.array(report["base_placement"])
    point = np.array(report["tool_points"][0])
    param = pincal.parametrise(calibrated)
    import pinocchio as pin

    phi = param.with_base_and_tool(param.nominal, pin.SE3(base[:3, :3], base[:3, 3]), point[None])
    pincal_error = _rms(PositionMeasurements(new, reference[:, :1], 1.0).position_errors(param, phi))

    start = time.perf_counter()
    baseline = fit_baseline(robot, data)
    baseline_seconds = time.perf_counter() - start
    baseline_error = _rms(baseline.position_errors(PositionMeasurements(new, reference[:, :1], 1.0)))

    print(f"{args.rows} UR5 rows, 20 um noise; error on 500 new configurations")
    print(f"{'':28s}{'seconds':>10s}{'RMS error um':>14s}")
    print(f"{'pincal calibrate (process)':28s}{pincal_seconds:10.2f}{pincal_error * 1e6:14.1f}")
    print(f"{'FD LM 6/joint (fit only)':28s}{baseline_seconds:10.2f}{baseline_error * 1e6:14.1f}")
    print(f"speed-up {baseline_seconds / pincal_seconds:.1f}x; baseline evaluations {baseline.nfev}")


def _rms(errors: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(errors**2, axis=-1))))


if __name__ == "__main__":
    main()
