"""Speed and memory of a whole `pincal dynamics` process on 100,000 samples of a 7-joint arm.

    .venv/bin/python benchmarks/dynamics_speed.py [--repeat 3]

Simulated Panda recordings (random Fourier trajectories inside the limits, friction, rotor inertia, 0.2 N m
torque noise) of 100,000 samples: 1 kHz for 100 s (Franka's rate) and 100 Hz for 1,000 s. Each is
identified by the `pincal dynamics` command as a user runs it (reading the CSV, signals, regressor,
base parameters, least squares, the consistent fit with its prior weight chosen on a later block,
held-out validation on the last quarter, URDF, report), timed as a whole process (wall and CPU) with its
peak resident memory (ru_maxrss of the child). Not timed: writing the simulated recordings.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PINCAL = [sys.executable, "-m", "pincal"]
#: The command line as `pincal` runs it, reporting its own peak resident memory on stderr when done.
MEASURED = [sys.executable, "-c", "import resource, sys; from pincal.cli import main; code = main(sys.argv[1:]); "
            "print('peak', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr); sys.exit(code)"]


def simulate(folder: Path, rate: float, duration: float) -> Path:
    out = folder / f"panda_{rate:g}hz.csv"
    subprocess.run([*PINCAL, "simulate", "panda", "--dynamics", "--trajectory", "random", "--duration", str(duration),
                    "--rate", str(rate), "--out", str(out), "--seed", "1"], check=True, capture_output=True)
    return out


def identify(folder: Path, data: Path) -> tuple[float, float, float, str]:
    """(wall [s], CPU [s], peak memory [MB], the held-out line) of one whole process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    done = subprocess.run([*MEASURED, "dynamics", "panda", "--data", str(data), "--out", str(folder / "id.urdf"),
                           "--report", str(folder / "dyn.json")], capture_output=True, text=True)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(done.stderr)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    peak = int(done.stderr.split("peak")[-1].split()[0]) / 1024.0
    rows = [line for line in done.stdout.splitlines() if line.strip().startswith("panda_joint")]
    return wall, cpu, peak, rows[0].strip() if rows else ""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print(f"{platform.node()}: {os.cpu_count()} cores, Python {platform.python_version()}, load "
          f"{os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        for rate, duration in ((1000.0, 100.0), (100.0, 1000.0)):
            data = simulate(folder, rate, duration)
            runs = [identify(folder, data) for _ in range(args.repeat)]
            walls, cpus, peaks = ([r[i] for r in runs] for i in range(3))
            print(f"100,000 samples at {rate:g} Hz: wall {min(walls):.2f}-{max(walls):.2f} s, CPU {min(cpus):.2f}-"
                  f"{max(cpus):.2f} s, peak memory {max(peaks):.0f} MB ({args.repeat} runs)")
            print(f"  first held-out line: {runs[0][3]}")


if __name__ == "__main__":
    main()
