"""Whole calibration time and peak memory against the number of rows (run by hand).

Each size runs in its own process so that peak memory (max RSS) is its own:

    .venv/bin/python benchmarks/scale.py [--sizes 100 1000 10000 100000]
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time


def one(rows: int) -> dict:
    import numpy as np

    import pincal

    robot = pincal.load_robot("ur5")
    rng = np.random.default_rng(0)
    truth = pincal.perturbed_truth(robot, rng)
    data = pincal.simulate_campaign(truth, rows, 20e-6, rng)
    calibrate = pincal.calibrate  # imported here: the fit is timed, not the first import of its modules
    start = time.perf_counter()
    result = calibrate(robot, data)
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # kB -> MB on Linux
    return {"rows": rows, "seconds": seconds, "peak_mb": peak, "iterations": result.iterations,
            "rms_after_um": result.rms_after * 1e6, "converged": result.converged}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 1000, 10000, 100000])
    parser.add_argument("--one", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(one(args.one)))
        return
    print(f"{'rows':>8s} {'seconds':>9s} {'us/row':>8s} {'peak MB':>8s} {'iterations':>10s} {'RMS after um':>12s}")
    for rows in args.sizes:
        output = subprocess.run([sys.executable, __file__, "--one", str(rows)], capture_output=True, text=True, check=True)
        r = json.loads(output.stdout.strip().splitlines()[-1])
        print(f"{r['rows']:8d} {r['seconds']:9.2f} {r['seconds'] / rows * 1e6:8.1f} {r['peak_mb']:8.0f} "
              f"{r['iterations']:10d} {r['rms_after_um']:12.1f}")


if __name__ == "__main__":
    main()
