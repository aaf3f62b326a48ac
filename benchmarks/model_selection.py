"""Joint error models and their selection: speed of ``pincal calibrate``, the one-step held-out error, recovery.

Three tables, run by hand:

    .venv/bin/python benchmarks/model_selection.py [--repeat 3] [--seeds 8]

The data sets are read as ``benchmarks/real_data.py`` reads them (``data/``,
and ``fanuc.csv`` where a copy is present).

1. The whole ``pincal calibrate`` process (a new Python process, imports
   included) on each shared data set, ``--model auto`` (the default) and
   ``--model geometric``: best wall and CPU seconds of ``--repeat`` runs
   (benchmarks/whole_process.py prints the same beside FIGAROH's process).
2. The held-out errors model selection decides on (one Gauss-Newton step per
   fold from the fit of all rows, :mod:`pincal.fit.fold_refit`) beside those of
   five real calibrations per candidate, on the same folds.
3. Simulated truths with joint errors: the calibrated weights' errors over
   their standard deviations (RMS and largest) over ``--seeds`` seeds, and
   how often auto chose the true model.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the pincal command line runs
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

import pincal  # noqa: E402
from real_data import SETS, locate  # noqa: E402
from pincal.fit.calibration import calibrate_geometry_then  # noqa: E402
from pincal.fit.fold_refit import one_step_cross_validation  # noqa: E402
from pincal.model.joint_errors import Payload  # noqa: E402
from pincal.measurements.from_table import model_from_table  # noqa: E402
from pincal.fit.model_selection import candidates, select_model  # noqa: E402
from pincal.campaigns.simulate import Perturbation, perturbed_truth, simulate_campaign  # noqa: E402
from pincal.fit.validation import fold_parts  # noqa: E402

TWO_KG = Payload(2.0, (0.0, 0.05, 0.1))
TRUTHS = [
    ("ur10", "tool0", Perturbation(harmonic=1e-3), Payload(), "harmonic"),
    ("panda", "panda_link8", Perturbation(harmonic=1e-3), Payload(), "harmonic"),
    ("panda", "panda_link8", Perturbation(compliance=5e-5), TWO_KG, "compliance"),
    ("tiago", "arm_tool_link", Perturbation(compliance=5e-5), TWO_KG, "compliance"),
    ("ur10", "tool0", Perturbation(), Payload(), "geometric"),
]


def process_seconds(argv: list[str], repeat: int) -> tuple[float, float]:
    """Best wall and CPU seconds of a command over ``repeat`` runs."""
    walls, cpus = [], []
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        subprocess.run(argv, check=True, capture_output=True,  # bytecode cached, as in an installed package
                       env={k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"})
        walls.append(time.perf_counter() - start)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return min(walls), min(cpus)


def present() -> list[tuple[Path, str, str]]:
    """(path, robot, tool) of the data sets that are here."""
    return [(locate(name), robot, tool) for name, robot, tool in SETS if locate(name) is not None]


def speed(repeat: int) -> None:
    pincal_cli = str(Path(sys.executable).parent / "pincal")
    print(f"whole `pincal calibrate` process, best of {repeat} [s] (wall / CPU)")
    print(f"{'data set':12s} {'auto':>13s} {'geometric':>13s}")
    with tempfile.TemporaryDirectory() as out:
        for path, robot, tool in present():
            name = path.name
            argv = [pincal_cli, "calibrate", robot, "--data", str(path), "--tool", tool, "--out",
                    f"{out}/c.urdf", "--report", f"{out}/r.json", "--quiet"]
            auto = process_seconds(argv, repeat)
            geometric = process_seconds(argv + ["--model", "geometric"], repeat)
            print(f"{name:12s} {auto[0]:6.2f} / {auto[1]:4.2f} {geometric[0]:6.2f} / {geometric[1]:4.2f}", flush=True)


def one_step_against_refits(folds: int = 5) -> None:
    print(f"\n{folds}-fold held-out RMS [mm]: one Gauss-Newton step per fold / {folds} real calibrations")
    for path, robot_name, tool in present():
        name = path.name
        robot = pincal.load_robot(robot_name, tool)
        measurements = model_from_table(pincal.read_measurements(path, robot.joint_names), 1e-5)
        tried, _ = candidates(robot)
        fitted = calibrate_geometry_then(robot, measurements, [c.models for c in tried])
        quick = [one_step_cross_validation(r, folds).rms_calibrated for r in fitted]
        errors = [[] for _ in tried]
        for (test,) in fold_parts((measurements,), folds):
            train = measurements.subset(np.setdiff1d(np.arange(measurements.n_rows), test))
            for k, result in enumerate(calibrate_geometry_then(robot, train, [c.models for c in tried])):
                errors[k].append(measurements.subset(test).position_errors(result.param, result.phi))
        exact = [np.sqrt(np.mean(np.sum(np.concatenate(e) ** 2, axis=1))) for e in errors]
        cells = "  ".join(f"{c.name} {q * 1e3:.3f} / {e * 1e3:.3f}" for c, q, e in zip(tried, quick, exact))
        print(f"{name:12s} {cells}", flush=True)


def recovery(seeds: int, rows: int = 80, noise: float = 20e-6) -> None:
    print(f"\nsimulated truths, {rows} tracker rows ({noise * 1e6:g} um), {seeds} seeds: (estimate - truth) / std")
    print(f"{'truth':28s} {'weights':>8s} {'RMS':>6s} {'max':>6s} {'> 3':>4s} {'auto right':>11s}")
    for robot_name, tool, perturbation, payload, expected in TRUTHS:
        robot = pincal.load_robot(robot_name, tool)
        z, right = [], 0
        for seed in range(seeds):
            rng = np.random.default_rng(seed)
            truth = perturbed_truth(robot, rng, perturbation, payload=payload)
            selection = select_model(robot, simulate_campaign(truth, rows, noise, rng), candidates(robot, payload)[0])
            right += selection.chosen == expected
            result = selection.result
            if truth.joint_errors is None or not result.param.has_joint_errors:
                continue
            for term, weight in zip(truth.joint_errors.terms, truth.joint_errors.weights):
                i = result.param.index(f"{robot.chain[term.joint].name}.{term.kind}")
                if result.identifiability.identified[i]:
                    z.append((result.phi[i] - weight) / result.std[i])
        z = np.abs(np.array(z)) if z else np.zeros(1)
        label = f"{robot_name} {expected}"
        print(f"{label:28s} {z.size:8d} {np.sqrt(np.mean(z**2)):6.2f} {z.max():6.2f} {int((z > 3).sum()):4d} "
              f"{right:5d} of {seeds}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--seeds", type=int, default=8)
    args = parser.parse_args()
    print(f"machine: {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}; OPENBLAS_NUM_THREADS="
          f"{os.environ['OPENBLAS_NUM_THREADS']}")
    speed(args.repeat)
    one_step_against_refits()
    recovery(args.seeds)


if __name__ == "__main__":
    main()
