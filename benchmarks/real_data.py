"""Held-out accuracy on the real data sets: nominal, pincal (geometry, and auto), and the FD baseline.

Each set is split into the same K folds for every method (seeded); each fold
is fitted on the other rows and judged on its own. "geometry" is pincal's
geometric model (``--model geometric``: pose rows' orientations weighed as
``--orientation-weight auto`` chooses, "(w)" where that is the estimated
weight); "chosen" is the joint error model
that ``pincal calibrate``'s default (``--model auto``) chooses on all rows,
and "auto" that model's held-out error (what ``pincal calibrate --cv 5``
reports: the model written, fitted fold by fold). "nested" chooses the
model again on each fold's training rows alone, so the choice never sees the
fold's held-out rows: the held-out error of the whole procedure.

"URDF" columns judge the calibrated URDF as a user loads it alone: each
fold's URDF (what ``pincal calibrate --out`` writes for that fold's fit) is
read back by Pinocchio, the base and tool are fitted to the fold's training
rows on it, and the held-out rows are predicted. "geometry URDF" is the
``--model geometric`` fit's, "auto URDF" the default's (with joint errors,
the geometry best used alone), "whole's geometry" the whole model's own
geometry written as a URDF without its joint errors (what pincal wrote before
the geometry alone; shown where auto chose joint errors). Run by hand:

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

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the pincal command line runs
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

import pincal  # noqa: E402
from fd_baseline import fit_baseline  # noqa: E402
from pincal.measurements.from_table import model_from_table  # noqa: E402
from pincal.fit.model_selection import calibrate_auto, candidates, refit_chosen, select_model  # noqa: E402
from pincal.fit.validation import cross_validate  # noqa: E402
from pincal.fit.geometry_alone import held_out_alone, urdf_alone  # noqa: E402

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
    print(f"{'data set':12s} {'rows':>5s} {'nominal':>9s} {'geometry':>9s} {'chosen':>13s} {'auto':>9s} {'change':>7s} "
          f"{'nested':>9s} {'change':>7s} {'FD 6/joint':>11s} {'geometry s':>11s} {'nested s':>9s} {'FD s':>7s}")
    urdf_lines = [f"{'data set':12s} {'geometry URDF':>14s} {'auto URDF':>10s} {'vs geometry':>12s} "
                  f"{'whole model':>12s} {'whole geometry':>15s}  (held-out [mm]; URDFs loaded by Pinocchio, base and "
                  "tool refitted on the training rows)"]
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
        tried, _ = candidates(robot)
        selection = select_model(robot, measurements, tried)
        start = time.perf_counter()  # --model geometric: pose rows weighed as the selection chose
        validation = cross_validate(robot, measurements, args.folds, args.seed, fit=refit_chosen((), selection.weighting))
        pincal_seconds = time.perf_counter() - start
        chosen = selection.chosen
        models = selection.result.param.error_models  # with the prior widths chosen
        if selection.weighting is not None and selection.weighting.chosen == "estimated":
            chosen += " (w)"  # pose rows: the orientation weight estimated from the residuals
        auto = cross_validate(robot, measurements, args.folds, args.seed, fit=refit_chosen(models, selection.weighting))
        start = time.perf_counter()
        nested = cross_validate(robot, measurements, args.folds, args.seed,
                                fit=lambda r, m, **kw: calibrate_auto(r, m, tried, **kw))
        nested_seconds = time.perf_counter() - start
        start = time.perf_counter()
        baseline = baseline_cv(robot, measurements, args.folds, args.seed)
        baseline_seconds = time.perf_counter() - start
        geometry = validation.rms_calibrated
        def urdf(fit, load=urdf_alone) -> float:
            return held_out_alone(robot, measurements, args.folds, args.seed, fit=fit, load=load).rms_alone

        geometric_urdf = urdf(refit_chosen((), selection.weighting))
        auto_urdf = urdf(refit_chosen(models, selection.weighting))
        whole_geometry = "-"
        if models:
            whole_geometry = f"{urdf(refit_chosen(models, selection.weighting), _whole_geometry_urdf) * 1e3:.3f}"
        urdf_lines.append(f"{name:12s} {geometric_urdf * 1e3:14.3f} {auto_urdf * 1e3:10.3f} "
                          f"{auto_urdf / geometric_urdf - 1:+12.1%} {auto.rms_calibrated * 1e3:12.3f} {whole_geometry:>15s}")
        print(
            f"{name:12s} {table.n_rows:5d} {validation.rms_nominal * 1e3:9.3f} {geometry * 1e3:9.3f} {chosen:>13s} "
            f"{auto.rms_calibrated * 1e3:9.3f} {auto.rms_calibrated / geometry - 1:+7.1%} "
            f"{nested.rms_calibrated * 1e3:9.3f} {nested.rms_calibrated / geometry - 1:+7.1%} {baseline * 1e3:11.3f} "
            f"{pincal_seconds:11.2f} {nested_seconds:9.2f} {baseline_seconds:7.2f}", flush=True
        )
    print("\n".join(urdf_lines))


def _whole_geometry_urdf(result):
    """The whole model's own geometry as a URDF, its joint errors left out: what pincal wrote before the geometry alone."""
    from dataclasses import replace

    return urdf_alone(replace(result, geometric=None))


if __name__ == "__main__":
    main()
