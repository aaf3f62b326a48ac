"""Exciting trajectories (pincal plan --trajectory): condition numbers against random ones, planning time, and
identification on simulated recordings of the planned trajectories.

    .venv/bin/python benchmarks/trajectory_planning.py [--arms ur10 panda kinova] [--seeds 1 2 3] [--random 50]

Per arm:

- ``pincal plan ARM --trajectory --duration 20 --out TRAJ.csv --report PLAN.json`` as a user runs it (every
  default: 5 harmonics, two 10-s periods, 100 Hz, the URDF's limits, self-collision checked, --time-limit 60),
  timed: wall clock, CPU time of the process, and the machine's load average (uptime) before and after;
- its base-regressor condition number against the median of ``--random`` random feasible Fourier
  trajectories of the same duration, period and harmonics, drawn as the planner draws them with another seed
  and checked against the same limits (pincal.campaigns.trajectory_design.random_baseline);
- per seed: a simulated truth (``pincal simulate ARM --dynamics --trajectory TRAJ.csv --seed S``: the
  planned file read back, 0.2 N m noise) identified with a 15-s random Fourier trajectory of the same truth
  held out; printed: the base parameters' errors over their standard deviations (share within 3, largest,
  RMS; least squares and the default consistent fit) and the held-out RMS over the noise.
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

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import numpy as np  # noqa: E402

import pincal  # noqa: E402
from pincal.campaigns.planning import Workspace  # noqa: E402
from pincal.campaigns.trajectory_design import random_baseline  # noqa: E402
from pincal.campaigns.trajectory_limits import TrajectoryLimits, effort_limits  # noqa: E402
from pincal.dynamics.recording_csv import read_recording  # noqa: E402
from pincal.dynamics.simulation import perturbed_dynamics, simulate_torques  # noqa: E402
from pincal.dynamics.trajectory import fourier_trajectory, joint_limits  # noqa: E402
from pincal.model.collision import self_collision  # noqa: E402
from pincal.model.path_collision import PathCollision  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from dynamics_simulated import recovery  # noqa: E402

ARMS = {"ur10": "tool0", "panda": "panda_link8", "kinova": "j2s6s200_end_effector", "xarm7": "link7"}
NOISE = 0.2
PINCAL = [sys.executable, "-m", "pincal"]


def plan(name: str, folder: Path) -> tuple[dict, float, float, tuple, tuple]:
    """Run the planner as a user does; its report, wall and CPU seconds, and the load before and after."""
    before = os.getloadavg()
    start, used = time.monotonic(), resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([*PINCAL, "plan", name, "--trajectory", "--duration", "20", "--out", str(folder / "traj.csv"),
                    "--report", str(folder / "plan.json")], check=True, stdout=subprocess.DEVNULL)
    wall = time.monotonic() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - used.ru_utime) + (after.ru_stime - used.ru_stime)
    return json.loads((folder / "plan.json").read_text()), wall, cpu, before, os.getloadavg()


def identified(name: str, folder: Path, seed: int) -> str:
    robot = pincal.load_robot(name, ARMS[name])
    recording = folder / f"rec{seed}.csv"
    subprocess.run([*PINCAL, "simulate", name, "--dynamics", "--trajectory", str(folder / "traj.csv"),
                    "--seed", str(seed), "--out", str(recording)],
                   check=True, stdout=subprocess.DEVNULL)
    truth = perturbed_dynamics(robot, np.random.default_rng(seed))  # the truth simulate --seed drew
    noise = np.random.default_rng(200 + seed)  # (not simulate's stream: the held-out noise is its own)
    held = simulate_torques(truth, fourier_trajectory(robot, 15.0, np.random.default_rng(100 + seed)), 100.0,
                            NOISE, noise, jitter=0.2)
    result = pincal.identify_dynamics(robot, read_recording(recording, robot), held_out=held)
    ls = result.least_squares
    ratio = np.array([s.rms["identified"] / NOISE for s in result.validation.joints])
    return (f"    seed {seed}: base {ls.base.n_base}, identified {ls.base.n_identified}; {recovery(result, truth)}; "
            f"held-out RMS / noise {ratio.mean():.3f} (worst joint {ratio.max():.3f})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", nargs="*", default=["ur10", "panda", "kinova"])
    parser.add_argument("--seeds", nargs="*", type=int, default=[1, 2, 3])
    parser.add_argument("--random", type=int, default=50)
    args = parser.parse_args()
    print(f"{os.cpu_count()} cores")
    for name in args.arms:
        with tempfile.TemporaryDirectory() as directory:
            folder = Path(directory)
            document, wall, cpu, before, after = plan(name, folder)
            robot = pincal.load_robot(name, ARMS[name])
            limits = TrajectoryLimits(robot, joint_limits(robot, 0.05), effort_limits(robot), None, Workspace(),
                                      PathCollision.of(self_collision(robot)))
            started = time.monotonic()
            random = random_baseline(limits, 20.0, 10.0, 5, 100.0, args.random, seed=1000)
            conditions = np.array([f.condition_number for f in random.figures])
            planned = document["condition_number"]
            print(f"{name}: planned condition number {planned:.4g} ({document['structural_base_parameters']} base "
                  f"parameters); {len(conditions)} random feasible (of {random.drawn} drawn; rejected "
                  f"{dict(random.rejected)}): median {np.median(conditions):.4g} (best {conditions.min():.4g}, "
                  f"worst {conditions.max():.4g}) -> planned / median {planned / np.median(conditions):.3f} "
                  f"[random drawn and checked in {time.monotonic() - started:.0f} s]")
            print(f"  planning: {wall:.1f} s wall, {cpu:.1f} s CPU (one process), search {document['search']}; "
                  f"load average before {before[0]:.2f}, after {after[0]:.2f} (1 min)")
            for seed in args.seeds:
                print(identified(name, folder, seed))


if __name__ == "__main__":
    main()
