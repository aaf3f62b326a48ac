"""Held-out torques on the two real recordings, on FIGAROH's splits, beside FIGAROH's published figures.

    .venv/bin/python benchmarks/dynamics_real.py [--sets tiago tx40] [--rates 4000,5000,6250]

- TIAGo (data/tiago_dynamics.csv, shipped; data/tiago_48_hey5.urdf): train rows 921-4149, held out
  4736-6791; torso and arm_1..4 scored (arm_5..7 efforts are zero on ~90% of the samples).
- Staubli TX40 (../shared/data/dynamics/staubli_tx40, or $PINCAL_SHARED_DATA; not shipped): train rows
  0-24750, held out 29250-45000, motor side, the rate stated (5 kHz, as FIGAROH assumes); converted by
  tools/convert_tx40_dynamics.py.

Per joint, the held-out RMS [N m, N] of recorded minus predicted torque for: FIGAROH's nominal URDF,
base-parameter OLS and physically consistent (LMI) fit (its documentation's figures); pincal's nominal URDF
(torque offsets fitted on the training rows), a plain OLS reference of the same physics (positions and
torques zero-phase filtered at a fixed cut-off, 20 Hz on the TX40 and 2 Hz on TIAGo as FIGAROH filters,
the full regressor solved by least squares, no weighting, no parallel filtering), pincal's weighted least
squares and its default (physically consistent) fit. "filtered": recorded and predicted torques both
low-pass filtered as the fit's (FIGAROH compares with its filtered, decimated torques); "raw": the
prediction against the recorded torque at the recorded instants. The same figures come from `pincal dynamics` (the command is printed).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the pincal command line runs
import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tools"))

import pincal  # noqa: E402
from convert_tx40_dynamics import HELD_OUT, OPTIONS, RATE, TRAIN, tx40_csv  # noqa: E402
from pincal.dynamics.equations import Equations  # noqa: E402
from pincal.dynamics.fit_rows import filtered_predictions  # noqa: E402
from pincal.dynamics.recording_files import parse_recording_argument, read_recording_argument  # noqa: E402
from pincal.dynamics.regressor import TorqueRegressor  # noqa: E402
from pincal.dynamics.signals import FilterSettings, process  # noqa: E402
from pincal.dynamics.transmission import Transmission, parse_transmission  # noqa: E402

SHARED = Path(os.environ.get("PINCAL_SHARED_DATA", REPO.parent / "shared" / "data"))

#: FIGAROH's held-out RMS (data/dynamics/README.md): nominal, base OLS, physically consistent.
FIGAROH = {
    "tiago": {"nominal": [1.09, 1.26, 4.01, 1.36, 1.48], "ols": [0.29, 1.34, 2.49, 1.35, 1.52],
              "lmi": [0.29, 1.32, 2.51, 1.33, 1.51]},
    "tx40": {"nominal": [8.10, 10.32, 4.13, 1.70, 2.68, 1.72], "ols": [6.64, 8.32, 4.28, 1.80, 2.65, 1.72],
             "lmi": [6.40, 8.21, 4.13, 1.72, 2.71, 1.73]},
}


def tiago() -> dict:
    robot = pincal.load_robot(REPO / "data" / "tiago_48_hey5.urdf", "arm_tool_link")
    transmission = Transmission.direct(robot.joint_names)
    data = REPO / "data" / "tiago_dynamics.csv"
    return {"robot": robot, "transmission": transmission, "train": f"{data}:rows=921-4149",
            "held": f"{data}:rows=4736-6791", "plain_cutoff": 2.0,
            "command": f"pincal dynamics data/tiago_48_hey5.urdf --tool arm_tool_link --data {data.relative_to(REPO)}"
                       f":rows=921-4149 --held-out {data.relative_to(REPO)}:rows=4736-6791 --out tiago_id.urdf "
                       "--report tiago_dyn.json"}


def tx40(folder: Path, rate: float = RATE) -> dict | None:
    source = SHARED / "dynamics" / "staubli_tx40"
    if not (source / "pos_read_data.csv").is_file():
        return None
    csv = folder / "tx40.csv"
    if not csv.is_file():
        csv.write_bytes(tx40_csv(source))
    robot = pincal.load_robot(source / "tx40_mdh_modified.urdf", "tool0")
    values = dict(zip(OPTIONS[1::2], OPTIONS[2::2]))
    transmission = parse_transmission(robot.joint_names, values["--gear-ratios"], [values["--coupling"]],
                                      values["--drive-gains"], values["--position-offsets"], True)
    return {"robot": robot, "transmission": transmission, "train": f"{csv}:rows={TRAIN[0]}-{TRAIN[1]},rate={rate:g}",
            "held": f"{csv}:rows={HELD_OUT[0]}-{HELD_OUT[1]},rate={rate:g}", "plain_cutoff": 20.0,
            "command": f"python tools/convert_tx40_dynamics.py --out tx40.csv; pincal dynamics {source}/"
                       f"tx40_mdh_modified.urdf --tool tool0 --data tx40.csv:rows=0-24750,rate={rate:g} --held-out "
                       f"tx40.csv:rows=29250-45000,rate={rate:g} {' '.join(OPTIONS)} --out tx40_id.urdf "
                       "--report tx40_dyn.json"}


def recordings(case: dict):
    read = [read_recording_argument(parse_recording_argument(case[k]), case["transmission"], None)
            for k in ("train", "held")]
    return read[0], read[1]


def plain_least_squares(case: dict, train, held, scored_joints: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """The reference: filter at a fixed cut-off, full regressor, ordinary least squares; held-out RMS
    (raw, filtered) per scored joint."""
    robot = case["robot"]
    regressor = TorqueRegressor(robot, case["transmission"])
    settings = FilterSettings(cutoff=case["plain_cutoff"])
    fitted, judged = process(train, settings), process(held, settings)
    usable = np.zeros(robot.n_joints, bool)
    usable[scored_joints] = True
    equations = Equations.build(regressor, fitted.fit, usable)
    system, target = equations.system(usable.astype(float))
    theta = np.linalg.lstsq(system, target, rcond=1e-10)[0]
    scored = judged.scored
    predicted = regressor.predict(theta, scored)
    smoothed = filtered_predictions(regressor, [theta], judged)[0]
    raw = np.sqrt(np.mean((scored.torques - predicted) ** 2, axis=0))
    filtered = np.sqrt(np.mean((scored.filtered_torques - smoothed) ** 2, axis=0))
    return raw[scored_joints], filtered[scored_joints]


def run(name: str, case: dict) -> dict:
    train, held = recordings(case)
    started = time.perf_counter()
    result = pincal.identify_dynamics(case["robot"], train, held_out=held, transmission=case["transmission"])
    seconds = time.perf_counter() - started
    scores = result.validation.joints
    joints = [case["robot"].joint_names.index(s.joint) for s in scores]
    plain_raw, plain_filtered = plain_least_squares(case, train, held, joints)
    figaroh = FIGAROH[name]
    print(f"\n{name}: {case['command']}")
    print(f"  cut-off {result.cutoff_text()}; {result.train_rows} torque rows; identification {seconds:.2f} s; "
          f"prior weight {result.consistent.weight:g}; every link consistent: {bool(result.consistent_bodies.all())}")
    header = (f"  {'joint':18s} {'FIGAROH nominal':>15s} {'OLS':>6s} {'LMI':>6s} | {'pincal nominal':>14s} "
              f"{'plain OLS':>10s} {'pincal LS':>10s} {'pincal':>8s} {'vs LMI':>7s} | raw: {'plain':>6s} "
              f"{'LS':>6s} {'pincal':>7s}")
    print(header)
    ratios = []
    for k, score in enumerate(scores):
        f = score.rms_filtered
        ratio = f["identified"] / figaroh["lmi"][k]
        ratios.append(ratio)
        print(f"  {score.joint:18s} {figaroh['nominal'][k]:15.2f} {figaroh['ols'][k]:6.2f} {figaroh['lmi'][k]:6.2f} | "
              f"{f['nominal']:14.3f} {plain_filtered[k]:10.3f} {f['least_squares']:10.3f} {f['identified']:8.3f} "
              f"{100 * (ratio - 1):+6.0f}% | {plain_raw[k]:11.3f} {score.rms['least_squares']:6.3f} "
              f"{score.rms['identified']:7.3f}")
    return {"result": result, "ratios": ratios}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sets", nargs="*", default=["tiago", "tx40"])
    parser.add_argument("--rates", default="4000,5000,6250", help="TX40: stated rates to compare [Hz]")
    args = parser.parse_args()
    print(f"pincal dynamics on real recordings ({os.uname().nodename}, {os.cpu_count()} cores)")
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        if "tiago" in args.sets:
            run("tiago", tiago())
        if "tx40" in args.sets:
            case = tx40(folder)
            if case is None:
                print(f"\ntx40: not shipped, and no copy in {SHARED / 'dynamics' / 'staubli_tx40'}: left out")
                return
            run("tx40", case)
            print("\n  tx40, the stated rate (no clock in the files): held-out RMS (raw) of the identified model")
            for rate in (float(r) for r in args.rates.split(",")):
                train, held = recordings(tx40(folder, rate))
                result = pincal.identify_dynamics(case["robot"], train, held_out=held,
                                                  transmission=case["transmission"])
                print(f"  {rate:7g} Hz: " + "  ".join(f"{s.rms['identified']:.3f}" for s in result.validation.joints)
                      + f"   (cut-off {result.cutoff:.3g} Hz)")


if __name__ == "__main__":
    main()
