"""Held-out accuracy on the real data sets: nominal, pincal, and the FD baseline.

Each set is split into the same K folds for every method (seeded); each fold
is fitted on the other rows and judged on its own. Run by hand:

    .venv/bin/python benchmarks/real_data.py [--folds 5] [--sets tiago.csv ...]

tiago, talos, ur10 and fr3 ship in the repository's data/ folder. fanuc.csv
states no licence and is not shipped: it is used where a copy is present (in
$PINCAL_SHARED_DATA, by default ../shared/data beside the repository), and
the run says when it is not.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import pincal  # noqa: E402
from fd_baseline import fit_baseline  # noqa: E402
from pincal.measurements.from_table import model_from_table  # noqa: E402
from pincal.validation import cross_validate  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
#: Shipped with the repository (data/README.md: sources and licences).
SHIPPED = REPO / "data"
#: Where data that may not be shipped is looked for.
SHARED = Path(os.environ.get("PINCAL_SHARED_DATA", REPO.parent / "shared" / "data"))

#: (file, robot, tool frame) as data/README.md describes them. pincal runs with its
#: defaults, as `pincal calibrate` without options does: the noise is estimated from the data.
SETS = [
    ("tiago.csv", "tiago", "wrist_ft_tool_link"),
    ("talos.csv", "talos", "gripper_left_base_link"),
    ("ur10.csv", "ur10", "tool0"),
    ("fr3.csv", "panda", "panda_link8"),
    ("fanuc.csv", "fanuc_r2000ic_165f", "tool0"),
]


def locate(name: str) -> Path | None:
    """The file in data/, else in the shared folder, else None."""
    for folder in (SHIPPED, SHARED):
        if (folder / name).is_file():
            return folder / name
    return None


def baseline_cv(robot, measurements, folds: int, seed: int) -> float:
    order = np.random.default_rng(seed).permutation(measurements.n_rows)
    errors = []
    for i in range(folds):
        test = np.sort(order[i::folds])
        train = np.setdiff1d(np.arange(measurements.n_rows), test)
        fit = fit_baseline(robot, measurements.subset(train))
        errors.append(fit.position_errors(measurements.subset(test)))
    e = np.concatenate(errors)
    return float(np.sqrt(np.mean(np.sum(e**2, axis=1))))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folds", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sets", nargs="+", choices=[s[0] for s in SETS], default=[s[0] for s in SETS],
                        help="data sets to run (default: all that are present)")
    args = parser.parse_args()
    print(f"{args.folds}-fold cross-validated RMS position error [mm] (seed {args.seed})")
    print(f"{'data set':12s} {'rows':>5s} {'nominal':>9s} {'pincal':>9s} {'FD 6/joint':>11s} {'pincal s':>9s} {'FD s':>7s}")
    for name, robot_name, tool in SETS:
        if name not in args.sets:
            continue
        path = locate(name)
        if path is None:
            print(f"{name:12s} not here: it states no licence, so it is not shipped; it is read from {SHARED} "
                  "(or $PINCAL_SHARED_DATA) where a copy is present")
            continue
        robot = pincal.load_robot(robot_name, tool)
        table = pincal.read_measurements(path, robot.joint_names)
        measurements = model_from_table(table, 1e-5)  # a relative weight: the level is estimated
        start = time.perf_counter()
        validation = cross_validate(robot, measurements, args.folds, args.seed)
        pincal_seconds = time.perf_counter() - start
        start = time.perf_counter()
        baseline = baseline_cv(robot, measurements, args.folds, args.seed)
        baseline_seconds = time.perf_counter() - start
        print(
            f"{name:12s} {table.n_rows:5d} {validation.rms_nominal * 1e3:9.3f} {validation.rms_calibrated * 1e3:9.3f} "
            f"{baseline * 1e3:11.3f} {pincal_seconds:9.2f} {baseline_seconds:7.2f}"
        )


if __name__ == "__main__":
    main()
