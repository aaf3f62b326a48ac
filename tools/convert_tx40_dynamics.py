"""Write FIGAROH's Staubli TX40 identification recording in pincal's recording format (motor side, no clock).

    .venv/bin/python tools/convert_tx40_dynamics.py --source ../shared/data/dynamics/staubli_tx40 --out out/tx40.csv

The source (thanhndv212/figaroh-examples @ c0b5c7f0fda10078be55104f9ee76ac106b7a5ee, Apache-2.0, Thanh
Nguyen, LAAS-CNRS / Toward) holds ``pos_read_data.csv`` (motor angles [rad], ``Joint_1..6``) and
``curr_data.csv`` (the motor torque signal, unit undocumented), 45,000 rows each, without a clock. Written:
``joint_1 .. joint_6`` (the motor angles, under the URDF's joint names) and ``joint_k.current`` (the
signal), no ``time`` column: read it with ``:rate=HZ`` and the transmission options in :data:`OPTIONS`
(gear ratios, the wrist coupling and the joint zeros of the data's README; drive gains 1, the signal's
unit being unknown). Not shipped: the benchmark and the tests convert the shared copy where present.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

JOINTS = tuple(f"joint_{k}" for k in range(1, 7))
#: The transmission of the TX40 as the data's README states it, as pincal dynamics options.
OPTIONS = (
    "--motor-positions",
    "--gear-ratios", "joint_1=32,joint_2=32,joint_3=45,joint_4=-48,joint_5=45,joint_6=32",
    "--coupling", "joint_6:joint_5=32",
    "--drive-gains", ",".join(f"{j}=1" for j in JOINTS),
    "--position-offsets", f"joint_2={-np.pi / 2!r},joint_3={np.pi / 2!r}",
)
#: FIGAROH's split (rows, as Python slices) and its assumed sample rate [Hz].
TRAIN, HELD_OUT, RATE = (0, 24750), (29250, 45000), 5000.0


def tx40_csv(source: Path) -> bytes:
    """The recording CSV's bytes from the two source files."""
    tables = []
    for name in ("pos_read_data.csv", "curr_data.csv"):
        header = (source / name).read_text().splitlines()[0].split(",")
        if header != [f"Joint_{k}" for k in range(1, 7)]:
            raise SystemExit(f"{source / name}: unexpected header {header}")
        tables.append(np.loadtxt(source / name, delimiter=",", skiprows=1))
    positions, signals = tables
    if positions.shape != signals.shape:
        raise SystemExit("the position and signal files differ in length")
    lines = [",".join([*JOINTS, *(f"{j}.current" for j in JOINTS)])]
    lines += [",".join(repr(float(v)) for v in row) for row in np.hstack([positions, signals])]
    return ("\n".join(lines) + "\n").encode()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", type=Path, default=Path("../shared/data/dynamics/staubli_tx40"))
    parser.add_argument("--out", type=Path, default=Path("out/tx40.csv"))
    args = parser.parse_args()
    args.out.write_bytes(tx40_csv(args.source))
    print(f"wrote {args.out}; identify with: pincal dynamics {args.source / 'tx40_mdh_modified.urdf'} --tool tool0 "
          f"--data {args.out}:rows={TRAIN[0]}-{TRAIN[1]},rate={RATE:g} --held-out "
          f"{args.out}:rows={HELD_OUT[0]}-{HELD_OUT[1]},rate={RATE:g} " + " ".join(OPTIONS)
          + " --out tx40_id.urdf --report tx40_dyn.json")


if __name__ == "__main__":
    main()
