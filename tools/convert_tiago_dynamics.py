"""Write data/tiago_dynamics.csv: FIGAROH's TIAGo identification recording in pincal's recording format.

Run by hand when the inputs change; the output is deterministic::

    .venv/bin/python tools/convert_tiago_dynamics.py --source ../shared/data/dynamics/tiago

The source (thanhndv212/figaroh-examples @ c0b5c7f0fda10078be55104f9ee76ac106b7a5ee, Apache-2.0, Thanh
Nguyen, LAAS-CNRS / Toward) holds three files with a clock ``t`` and columns ``- <joint>_position`` /
``_velocity`` / ``_effort``. Written: ``time`` [s]; the positions [m, rad] under the joint names;
``<joint>.velocity`` (the controller's filtered estimate, kept to show its lag); ``<joint>.effort``
[N, N m] = raw x reduction ratio x motor constant, with the manufacturer's nominal constants (signs
included) from the data's README. Numbers are written with 9, 6 and 7 significant digits (the
encoders resolve about 1e-5 rad, the raw efforts are written to 1e-3).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

JOINTS = ("torso_lift_joint", *(f"arm_{k}_joint" for k in range(1, 8)))
RATIO = np.array([1.0, 100, 100, 100, 100, 336, 336, 336])
MOTOR_CONSTANT = np.array([1.0, 0.136, 0.136, -0.087, -0.087, -0.0613, -0.0613, -0.0613])


def read(path: Path, suffix: str) -> tuple[np.ndarray, np.ndarray]:
    header = path.read_text().splitlines()[0].split(",")
    expected = ["t", *(f"- {j}_{suffix}" for j in JOINTS)]
    if header != expected:
        raise SystemExit(f"{path}: unexpected header {header}")
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    return table[:, 0], table[:, 1:]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", type=Path, default=Path("../shared/data/dynamics/tiago"))
    parser.add_argument("--out", type=Path, default=Path("data/tiago_dynamics.csv"))
    args = parser.parse_args()
    t, position = read(args.source / "tiago_position.csv", "position")
    tv, velocity = read(args.source / "tiago_velocity.csv", "velocity")
    te, raw = read(args.source / "tiago_effort.csv", "effort")
    if not (np.array_equal(t, tv) and np.array_equal(t, te)):
        raise SystemExit("the three files do not share one clock")
    effort = raw * RATIO * MOTOR_CONSTANT + 0.0  # (+ 0.0: no "-0" cells)
    header = ["time", *JOINTS, *(f"{j}.velocity" for j in JOINTS), *(f"{j}.effort" for j in JOINTS)]
    lines = [",".join(header)]
    for k in range(len(t)):
        cells = [f"{t[k]:.9g}", *(f"{v:.9g}" for v in position[k]), *(f"{v:.6g}" for v in velocity[k]),
                 *(f"{v:.7g}" for v in effort[k])]
        lines.append(",".join(cells))
    args.out.write_text("\n".join(lines) + "\n")
    print(f"wrote {len(t)} samples to {args.out}")


if __name__ == "__main__":
    main()
