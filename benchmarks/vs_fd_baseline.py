"""pincal against finite-difference Levenberg-Marquardt fits (6 error parameters per joint), 1,000 UR5 rows.

pincal is timed as a whole process (`pincal calibrate` on a CSV: interpreter,
imports, reading, fit, identifiability, uncertainty, URDF and report writing;
the best of 5 runs, with Python's bytecode cache on as in any installed
package) and in process (``pincal.calibrate`` alone); the baselines in process
(their fit alone), evaluated lean or the way FIGAROH evaluates its model (see
``fd_baseline.py``). Accuracy: RMS error on 500 new configurations against the
simulated truth. Run by hand:

    .venv/bin/python benchmarks/vs_fd_baseline.py [--rows 1000]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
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
        pincal_seconds, report, calibrated = _pincal_process(robot, data, Path(tmp))
    base = np.array(report["base_placement"])
    point = np.array(report["tool_points"][0])
    param = pincal.parametrise(calibrated)
    import pinocchio as pin

    phi = param.with_base_and_tool(param.nominal, pin.SE3(base[:3, :3], base[:3, 3]), point[None])
    held_out = PositionMeasurements(new, reference[:, :1], 1.0)
    pincal_error = _rms(held_out.position_errors(param, phi))
    start = time.perf_counter()
    fit = pincal.calibrate(robot, data)
    in_process = time.perf_counter() - start
    fit_error = _rms(held_out.position_errors(fit.param, fit.phi))

    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    print(f"{args.rows} UR5 rows, 20 um noise; error on 500 new configurations")
    print(f"{'':38s}{'seconds':>9s}{'RMS error um':>14s}{'evaluations':>13s}{'speed-up':>10s}")
    rows = []
    for label, as_figaroh in (("FD LM 6/joint, lean (fit)", False), ("FD LM 6/joint, as FIGAROH (fit)", True)):
        start = time.perf_counter()
        baseline = fit_baseline(robot, data, as_figaroh=as_figaroh)
        rows.append((label, time.perf_counter() - start, _rms(baseline.position_errors(held_out)), baseline.nfev))
    print(f"{'pincal calibrate (whole process)':38s}{pincal_seconds:9.2f}{pincal_error * 1e6:14.1f}")
    print(f"{'pincal.calibrate (in process)':38s}{in_process:9.3f}{fit_error * 1e6:14.1f}")
    for label, seconds, error, evaluations in rows:
        print(f"{label:38s}{seconds:9.2f}{error * 1e6:14.1f}{evaluations:13d}{seconds / pincal_seconds:9.1f}x")


def _pincal_process(robot, data, tmp: Path):
    """Best wall time of 5 ``pincal calibrate`` runs, its report, and the calibrated robot."""
    csv = tmp / "data.csv"
    write_measurements(csv, robot.joint_names, data.joint_positions, data.points)
    command = [str(Path(sys.executable).parent / "pincal"), "calibrate", "ur5", "--data", str(csv), "--noise", "2e-5",
               "--out", str(tmp / "cal.urdf"), "--report", str(tmp / "r.json"), "--quiet"]
    environment = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    seconds = []
    for _ in range(6):  # the first run also writes the bytecode cache
        start = time.perf_counter()
        subprocess.run(command, check=True, env=environment)
        seconds.append(time.perf_counter() - start)
    report = json.loads((tmp / "r.json").read_text())
    return min(seconds[1:]), report, pincal.load_robot(str(tmp / "cal.urdf"), "tool0")


def _rms(errors: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(errors**2, axis=-1))))


if __name__ == "__main__":
    main()
