"""The memory estimates of pincal.cli.resources against measured peaks, and BLAS threads against time (run by hand).

Each case runs in its own process; the peak is the numpy and Python memory
traced by tracemalloc over the command (the process's baseline excluded),
compared with the estimate that pincal.cli.options refuses sizes by. Then the
whole `pincal.calibrate` time at one and two OpenBLAS threads:

    .venv/bin/python benchmarks/memory_estimates.py [--rows 20000]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

CASES = [  # (command, what the estimate is for)
    ("calibrate", 1, 4000), ("calibrate", 10, 200), ("calibrate", 50, 20),
    ("calibrate", 300, 20), ("calibrate", 1000, 10),  # markers eliminated by the Schur complement
    ("simulate", 1, 20000), ("simulate", 4, 5000),
    ("plan", 1, 8000), ("plan", 4, 2000),
    ("identify", 1, 8000), ("identify", 4, 2000),
]


def _table(path: Path, markers: int, rows: int) -> None:
    import numpy as np

    rng = np.random.default_rng(0)
    joints = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
              "wrist_3_joint"]
    header = joints + ([f"{a}{k}" for k in range(1, markers + 1) for a in "xyz"] if markers > 1 else ["x", "y", "z"])
    lines = [",".join(header)]
    lines += [",".join(map(repr, np.r_[rng.uniform(-3, 3, 6), rng.uniform(-1, 1, 3 * markers)].tolist()))
              for _ in range(rows)]
    path.write_text("\n".join(lines) + "\n")


def one(command: str, markers: int, size: int) -> dict:
    import tracemalloc

    from pincal.cli import main
    from pincal.model.parametrisation import parametrise
    from pincal.cli.resources import design_bytes, fit_bytes, simulation_bytes
    from pincal.model.robot import load_robot

    robot = load_robot("ur10", "tool0")
    folder = Path(tempfile.mkdtemp())
    args = {
        "calibrate": ["calibrate", "ur10", "--data", str(folder / "d.csv"), "--tool", "tool0", "--out",
                      str(folder / "o.urdf"), "--report", str(folder / "r.json"), "--quiet", "--allow-unconverged"],
        "simulate": ["simulate", "ur10", "--n", str(size), "--markers", str(markers), "--out", str(folder / "s.csv"),
                     "--no-collision-check"],
        "plan": ["plan", "ur10", "--n", "20", "--candidates", str(size), "--markers", str(markers), "--out",
                 str(folder / "p.csv"), "--no-collision-check"],
        "identify": ["identify", "ur10", "--rows", str(size), "--markers", str(markers)],
    }[command]
    param = parametrise(robot, markers)
    size_parameters = param.size
    if command == "calibrate":
        from pincal.fit.local_blocks import local_family

        family = local_family(param)
        _table(folder / "d.csv", markers, size)
        estimate = fit_bytes(3 * markers * size, size_parameters, 0 if family is None else family.blocks.size)
    elif command == "simulate":
        estimate = simulation_bytes(size, robot.n_joints + 3 * markers + 4)
    else:
        estimate = design_bytes(size, 3 * markers, size_parameters)
    tracemalloc.start()
    with contextlib.redirect_stdout(io.StringIO()):
        main(args)
    peak = tracemalloc.get_traced_memory()[1]
    return {"command": command, "markers": markers, "size": size, "peak_mb": peak / 2**20, "estimate_mb": estimate / 2**20}


def _calibrate_seconds(rows: int, threads: str) -> float:
    code = f"""
import time, numpy as np, pincal
robot = pincal.load_robot("ur10", "tool0")
rng = np.random.default_rng(0)
data = pincal.simulate_campaign(pincal.perturbed_truth(robot, rng), {rows}, 1e-5, rng)
best = 1e9
from pincal.fit import registration
for _ in range(3):
    registration._REGISTRATIONS.clear()  # each fit from scratch (no memo)
    start = time.perf_counter(); pincal.calibrate(robot, data); best = min(best, time.perf_counter() - start)
print(best)
"""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": threads}
    return float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                                check=True).stdout.split()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=20000, help="rows of the BLAS-thread comparison")
    parser.add_argument("--one", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(one(args.one[0], int(args.one[1]), int(args.one[2]))))
        return
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    print(f"{'command':>10s} {'markers':>7s} {'size':>7s} {'peak MB':>8s} {'estimate MB':>11s} {'ratio':>6s}")
    for command, markers, size in CASES:
        output = subprocess.run([sys.executable, __file__, "--one", command, str(markers), str(size)],
                                capture_output=True, text=True, check=True)
        r = json.loads(output.stdout.strip().splitlines()[-1])
        print(f"{r['command']:>10s} {r['markers']:7d} {r['size']:7d} {r['peak_mb']:8.1f} {r['estimate_mb']:11.1f} "
              f"{r['estimate_mb'] / r['peak_mb']:6.2f}")
    for threads in ("1", "2"):
        print(f"pincal.calibrate, {args.rows} UR10 rows, OPENBLAS_NUM_THREADS={threads}: "
              f"{_calibrate_seconds(args.rows, threads):.2f} s (best of 3)")


if __name__ == "__main__":
    main()
