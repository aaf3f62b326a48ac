"""pincal against FIGAROH (figaroh-plus 1.0.2 from PyPI): fit time and held-out accuracy on the same data.

Data sets: a simulated UR5 (known perturbed geometry, 1,000 rows of one
marker, 20 um noise), judged by the RMS error against the truth on 500 new
configurations [um]; and FIGAROH's own recordings, shipped in data/
(tiago.csv, talos.csv, ur10.csv), judged by the 5-fold cross-validated RMS
position error on held-out rows [mm], with the folds of real_data.py.

pincal: ``pincal.calibrate`` with its defaults, in this process. FIGAROH:
``BaseCalibration`` with ``full_params`` (6 error parameters per joint, before
its own selection of the identifiable ones), unknown base and marker frames,
its default cost function and Levenberg-Marquardt solve, run by
figaroh_driver.py in FIGAROH's venv; the two exchange CSV and JSON files.
"fit s" is the sum over a data set's fits (pincal.calibrate; FIGAROH's
initialize() + solve(), timed in its process); "process s" is the whole
FIGAROH run of the data set (interpreter, imports, URDF and meshes, every
fit). Both models are judged by this script on the same held-out points.
Run by hand:

    .venv/bin/python benchmarks/vs_figaroh.py [--figaroh-python /tmp/fvenv/bin/python]

FIGAROH is optional: without it the script says how to install it and exits.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))

from real_data import SETS as REAL_SETS

import pincal
from pincal.fit.calibration import calibrate
from pincal.measurements import PoseMeasurements
from pincal.measurements.from_table import model_from_table

DRIVER = Path(__file__).resolve().with_name("figaroh_driver.py")
INSTALL = "python3 -m venv /tmp/fvenv && /tmp/fvenv/bin/pip install figaroh"
#: FIGAROH's own data sets among real_data.SETS.
FIGAROH_SETS = ("tiago.csv", "talos.csv", "ur10.csv")


@dataclass(frozen=True)
class Split:
    """A training set and the held-out points that judge a model fitted to it.

    Attributes:
        train: pincal measurement model of the training rows.
        test_joints: (M, n) held-out joint readings in chain order.
        test_points: (M, K, 3) measured (or true) marker positions there [m].
    """

    train: object
    test_joints: np.ndarray
    test_points: np.ndarray


@dataclass(frozen=True)
class Outcome:
    """One method on one data set: its fits' seconds and held-out errors, or why it has none."""

    seconds: float = float("nan")
    errors: np.ndarray | None = None
    parameters: str = "-"
    evaluations: str = "-"
    process_seconds: float | None = None
    note: str = ""


def figaroh_version(python: str) -> str | None:
    """FIGAROH's version and Python in the venv of ``python``, or None if figaroh cannot be imported there."""
    if not Path(python).is_file():
        return None
    probe = "import figaroh, importlib.metadata as m, platform; print(m.version('figaroh'), platform.python_version())"
    run = subprocess.run([python, "-c", probe], check=False, capture_output=True, text=True)
    if run.returncode != 0:
        return None
    version, python_version = run.stdout.split()
    return f"{version} (Python {python_version})"


def simulated_splits(seed: int) -> tuple[pincal.Robot, list[Split]]:
    """The UR5 campaign of vs_fd_baseline.py and the truth on 500 new configurations."""
    robot = pincal.load_robot("ur5")
    rng = np.random.default_rng(seed)
    truth = pincal.perturbed_truth(robot, rng)
    data = pincal.simulate_campaign(truth, 1000, 20e-6, rng)
    new = robot.random_joint_positions(500, rng, 0.05)
    return robot, [Split(data, new, truth.measure(new)[:, : data.n_markers])]


def cross_validation_splits(table, noise: float, folds: int, seed: int) -> list[Split]:
    """The folds of real_data.py (and of pincal.fit.validation.cross_validate) for one table."""
    measurements = model_from_table(table, noise)
    order = np.random.default_rng(seed).permutation(table.n_rows)
    splits = []
    for i in range(folds):
        test = np.sort(order[i::folds])
        train = np.setdiff1d(np.arange(table.n_rows), test)
        splits.append(Split(measurements.subset(train), table.joint_positions[test], table.points[test]))
    return splits


def held_out_errors(split: Split, predicted: np.ndarray) -> np.ndarray:
    """(R, 3) measured minus predicted position of every held-out point [m]."""
    errors = split.test_points - predicted
    return errors[np.all(np.isfinite(errors), axis=2)]


def run_pincal(robot, splits: list[Split]) -> Outcome:
    """pincal.calibrate on each training set, timed, judged on its held-out points."""
    seconds, errors, parameters, iterations = 0.0, [], set(), 0
    for split in splits:
        start = time.perf_counter()
        result = calibrate(robot, split.train)
        seconds += time.perf_counter() - start
        errors.append(held_out_errors(split, result.predict(split.test_joints)))
        parameters.add(result.identifiability.n_identifiable)
        iterations += result.iterations
    return Outcome(seconds, np.concatenate(errors), _span(parameters), str(iterations))


def write_figaroh_csv(path: Path, joint_names: tuple[str, ...], measurements) -> None:
    """Training rows in FIGAROH's layout: x1, y1, z1 (phix1, phiy1, phiz1 for poses), ..., then the joints."""
    if isinstance(measurements, PoseMeasurements):
        rpy = np.array([pin.rpy.matrixToRpy(r) for r in measurements.rotations])
        values, header = np.hstack([measurements.positions, rpy]), ["x1", "y1", "z1", "phix1", "phiy1", "phiz1"]
    else:
        values = measurements.points.reshape(measurements.n_rows, -1)
        header = [f"{axis}{k + 1}" for k in range(measurements.n_markers) for axis in "xyz"]
    with open(path, "w", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(header + list(joint_names))
        writer.writerows(np.hstack([values, measurements.joint_positions]).tolist())


def run_figaroh(python: str, robot, splits: list[Split]) -> Outcome:
    """FIGAROH on each training set, in one run of figaroh_driver.py, judged on the held-out points."""
    first = splits[0].train
    with tempfile.TemporaryDirectory() as tmp:
        fits = []
        for i, split in enumerate(splits):
            data = Path(tmp) / f"train_{i}.csv"
            write_figaroh_csv(data, robot.joint_names, split.train)
            fits.append({"data": str(data), "test_joints": split.test_joints.tolist()})
        job = {
            "robot": Path(robot.urdf_path).stem,
            "urdf": str(Path(robot.urdf_path).resolve()),
            # Where package:// meshes resolve: the directories above the URDF file.
            "package_dirs": [str(p) for p in Path(robot.urdf_path).resolve().parents],
            "tool_frame": robot.tool_frame,
            "joints": list(robot.joint_names),
            "markers": 1 if isinstance(first, PoseMeasurements) else first.n_markers,
            "orientation": isinstance(first, PoseMeasurements),
            "fits": fits,
        }
        job_path, result_path = Path(tmp) / "job.json", Path(tmp) / "result.json"
        job_path.write_text(json.dumps(job))
        start = time.perf_counter()
        command = [python, str(DRIVER), str(job_path), str(result_path)]
        run = subprocess.run(command, check=False, capture_output=True, text=True)
        process = time.perf_counter() - start
        if run.returncode != 0:
            last = (run.stderr.strip().splitlines() or [f"driver exited with code {run.returncode}"])[-1]
            return Outcome(process_seconds=process, note=_short(last))
        results = json.loads(result_path.read_text())["fits"]
    failure = next((r["error"] for r in results if "error" in r), None)
    if failure is not None:
        return Outcome(process_seconds=process, note=_short(failure))
    errors = [held_out_errors(s, np.array(r["predictions"])) for s, r in zip(splits, results)]
    unconverged = sum(not r["converged"] for r in results)
    excluded = sum(r["excluded"] for r in results)
    notes = [f"solver did not converge in {unconverged} of {len(results)} fits"] if unconverged else []
    notes += [f"{excluded} training rows excluded as outliers"] if excluded else []
    return Outcome(
        seconds=sum(r["seconds"] for r in results),
        errors=np.concatenate(errors),
        parameters=_span({r["parameters"] for r in results}),
        evaluations=str(sum(r["evaluations"] for r in results)),
        process_seconds=process,
        note="; ".join(notes),
    )


def print_table(title: str, unit: str, scale: float, outcomes: dict[str, Outcome]) -> None:
    """One data set: a row per method."""
    print(f"\n{title}")
    print(f"{'method':9s}{'fit s':>9s}{'process s':>11s}{'RMS ' + unit:>10s}{'params':>9s}{'evals':>8s}  note")
    for name, o in outcomes.items():
        process = "-" if o.process_seconds is None else f"{o.process_seconds:.2f}"
        error = "-" if o.errors is None else f"{_rms(o.errors) * scale:.{1 if unit == 'um' else 3}f}"
        seconds = "-" if o.errors is None else f"{o.seconds:.2f}"
        print(f"{name:9s}{seconds:>9s}{process:>11s}{error:>10s}{o.parameters:>9s}{o.evaluations:>8s}  {o.note}")


def compare(python: str, robot, splits: list[Split]) -> dict[str, Outcome]:
    """Both methods on the same splits."""
    return {"pincal": run_pincal(robot, splits), "FIGAROH": run_figaroh(python, robot, splits)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figaroh-python", default="/tmp/fvenv/bin/python", help="python of FIGAROH's venv")
    parser.add_argument("--folds", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--data", default=str(Path(__file__).resolve().parents[1] / "data"))
    args = parser.parse_args()
    version = figaroh_version(args.figaroh_python)
    if version is None:
        print(f"FIGAROH is not installed for {args.figaroh_python} (optional): install it with `{INSTALL}`")
        return
    start = time.perf_counter()
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"Python {platform.python_version()}, load average {os.getloadavg()[0]:.2f}; "
        f"FIGAROH {version} at {args.figaroh_python}"
    )
    print(
        "fit s: sum over the data set's fits; params: estimated parameters per fit (pincal: identifiable);\n"
        "evals: pincal solver iterations (one residual and analytic Jacobian each), FIGAROH cost-function\n"
        "evaluations (finite-difference Jacobian columns included)"
    )
    robot, splits = simulated_splits(args.seed)
    print_table(
        "Simulated UR5: 1,000 rows, 20 um noise, 1 marker; RMS error against the truth on 500 new configurations",
        "um",
        1e6,
        compare(args.figaroh_python, robot, splits),
    )
    noise = 1e-5  # a relative weight, as real_data.py reads the sets: pincal estimates the level
    for name, robot_name, tool in REAL_SETS:
        if name not in FIGAROH_SETS:
            continue
        robot = pincal.load_robot(robot_name, tool)
        table = pincal.read_measurements(Path(args.data) / name, robot.joint_names)
        kind = "poses" if table.orientations is not None else f"{table.n_markers} marker(s)"
        splits = cross_validation_splits(table, noise, args.folds, args.seed)
        print_table(
            f"{name}: {table.n_rows} rows, {kind}; {args.folds}-fold cross-validated RMS position error on held-out rows",
            "mm",
            1e3,
            compare(args.figaroh_python, robot, splits),
        )
    print(f"\ntotal {time.perf_counter() - start:.0f} s")


def _rms(errors: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(errors**2, axis=1))))


def _span(values: set[int]) -> str:
    return f"{min(values)}" if len(values) == 1 else f"{min(values)}-{max(values)}"


def _short(message: str, limit: int = 90) -> str:
    return message if len(message) <= limit else message[: limit - 3] + "..."


if __name__ == "__main__":
    main()
