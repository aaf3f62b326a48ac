"""Many markers: a dense marker cloud (rows x 1,000 markers) with the markers eliminated by the Schur complement.

1. The whole `pincal calibrate` process with defaults (model selection
   included; bytecode cached) on rows x markers tables, wall and CPU, with
   its peak memory (max RSS) beside the estimate that refuses oversized runs
   (pincal.cli.resources.fit_bytes), and ``pincal.calibrate`` in process.
2. The anchor, in the same run: the dense path (the local family switched
   off) against the Schur path on a size where the dense one still runs,
   in process, with the largest difference of their parameters.

    .venv/bin/python benchmarks/markers.py [--sizes 10x1000 100x1000] [--anchor 10x150]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the pincal command line runs

PINCAL = str(Path(sys.executable).with_name("pincal"))
ENVIRONMENT = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def _campaign(rows: int, markers: int, seed: int = 0):
    import numpy as np

    import pincal

    robot = pincal.load_robot("ur10", "tool0")
    rng = np.random.default_rng(seed)
    return robot, pincal.simulate_campaign(pincal.perturbed_truth(robot, rng, n_markers=markers), rows, 1e-5, rng)


def whole_process(rows: int, markers: int) -> dict:
    """The command on a table of ``rows`` x ``markers``: wall, CPU, peak memory and the estimate."""
    from pincal.cli.resources import fit_bytes
    from pincal.fit.local_blocks import local_family
    from pincal.io.measurements_csv import write_measurements
    from pincal.model.parametrisation import parametrise

    robot, data = _campaign(rows, markers)
    param = parametrise(robot, markers)
    family = local_family(param)
    estimate = fit_bytes(3 * rows * markers, param.size, 0 if family is None else family.blocks.size)
    with tempfile.TemporaryDirectory() as folder:
        table = Path(folder) / "cloud.csv"
        write_measurements(table, robot.joint_names, data.joint_positions, data.points)
        argv = ["/usr/bin/time", "-f", "%M", PINCAL, "calibrate", "ur10", "--data", str(table), "--tool", "tool0",
                "--out", f"{folder}/c.urdf", "--report", f"{folder}/r.json", "--quiet"]
        subprocess.run(argv[3:], check=True, capture_output=True, env=ENVIRONMENT)  # warms the bytecode cache
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        run = subprocess.run(argv, check=True, capture_output=True, text=True, env=ENVIRONMENT)
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        report = json.loads((Path(folder) / "r.json").read_text())
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    peak = int(run.stderr.strip().splitlines()[-1]) / 1024
    return {"wall": wall, "cpu": cpu, "peak_mb": peak, "estimate_mb": estimate / 2**20,
            "rms_after_um": report["rms_after"] * 1e6, "model": report["model_selection"]["chosen"]}


def in_process(rows: int, markers: int, dense: bool = False):
    """``pincal.calibrate`` on the same campaign, in this process: (result, seconds of CPU)."""
    import pincal
    import pincal.fit.local_blocks as local_blocks
    from pincal.fit import registration

    robot, data = _campaign(rows, markers)
    saved = local_blocks.LOCAL_MIN
    local_blocks.LOCAL_MIN = 10**9 if dense else saved
    registration._REGISTRATIONS.clear()
    try:
        start = time.process_time()
        result = pincal.calibrate(robot, data)
        return result, time.process_time() - start
    finally:
        local_blocks.LOCAL_MIN = saved


def _size(text: str) -> tuple[int, int]:
    rows, markers = text.lower().split("x")
    return int(rows), int(markers)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", nargs="+", default=["10x1000", "100x1000"])
    parser.add_argument("--anchor", default="10x150", help="rows x markers where the dense path is timed too")
    args = parser.parse_args()
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; UR10, 10 um noise")
    print(f"{'rows x markers':>15s} {'process wall s':>15s} {'CPU s':>7s} {'peak MB':>8s} {'estimate MB':>12s} "
          f"{'in process CPU s':>17s} {'RMS um':>7s} {'model':>10s}")
    for size in args.sizes:
        rows, markers = _size(size)
        r = whole_process(rows, markers)
        _, seconds = in_process(rows, markers)
        print(f"{size:>15s} {r['wall']:15.2f} {r['cpu']:7.2f} {r['peak_mb']:8.0f} {r['estimate_mb']:12.0f} "
              f"{seconds:17.2f} {r['rms_after_um']:7.2f} {r['model']:>10s}", flush=True)
    rows, markers = _size(args.anchor)
    reduced, reduced_seconds = in_process(rows, markers)
    dense, dense_seconds = in_process(rows, markers, dense=True)
    import numpy as np

    difference = float(np.max(np.abs(reduced.phi - dense.phi)))
    print(f"anchor {args.anchor}, pincal.calibrate CPU: Schur {reduced_seconds:.2f} s, dense {dense_seconds:.2f} s "
          f"({dense_seconds / reduced_seconds:.0f}x); largest parameter difference {difference:.1e}; "
          f"load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
