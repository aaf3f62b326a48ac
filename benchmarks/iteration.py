"""Cost of one Gauss-Newton iteration against the kinematics floor (run by hand).

The floor is Pinocchio computing the tool frame's Jacobian at every row
(computeJointJacobians + updateFramePlacements + getFrameJacobian, one call
per row). One iteration is a linearisation, the step, and the cost of the
new point, on a UR5 with one marker. The two are timed in turns, 25 times
each, and the best of each is kept (this VM's timings swing by half from
run to run; the median ratio is printed too). BLAS runs on one thread unless
OPENBLAS_NUM_THREADS says otherwise:

    .venv/bin/python benchmarks/iteration.py [--rows 1000 10000]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

# One core for both sides, as the floor runs on one (set before numpy loads
# OpenBLAS; on these small products two threads only add wake-up jitter).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

import pincal  # noqa: E402
from pincal.fit.solver import SolverOptions, solve  # noqa: E402


def floor_seconds(robot, joint_positions) -> float:
    model, data, frame = robot.chain_model, robot.chain_model.createData(), robot.tool_frame_id
    start = time.perf_counter()
    for q in robot.configuration(joint_positions):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
    return time.perf_counter() - start


def iteration_seconds(result) -> float:
    start_point = result.stages[1].solver.phi  # the full stage's start: real steps, not a converged point
    start = time.perf_counter()
    solved = solve(result.problem, start_point, result.identifiability.free, SolverOptions(max_iterations=3))
    return (time.perf_counter() - start) / solved.iterations


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, nargs="+", default=[1000, 10000])
    args = parser.parse_args()
    robot = pincal.load_robot("ur5")
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"pin {pin.__version__}, numpy {np.__version__}, OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}")
    print(f"{'rows':>7s} {'floor ms':>9s} {'us/row':>7s} {'iteration ms':>13s} {'ratio':>6s} {'median ratio':>13s}")
    for rows in args.rows:
        rng = np.random.default_rng(0)
        data = pincal.simulate_campaign(pincal.perturbed_truth(robot, rng), rows, 20e-6, rng)
        result = pincal.calibrate(robot, data)
        pairs = np.array([(floor_seconds(robot, data.joint_positions), iteration_seconds(result)) for _ in range(25)])
        floor, iteration = pairs.min(axis=0)
        median = float(np.median(pairs[:, 1] / pairs[:, 0]))
        print(f"{rows:7d} {floor * 1e3:9.2f} {floor / rows * 1e6:7.2f} {iteration * 1e3:13.2f} {iteration / floor:6.1f}"
              f" {median:13.1f}")


if __name__ == "__main__":
    main()
