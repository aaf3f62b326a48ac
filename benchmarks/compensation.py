"""`pincal compensate` on 10,000 targets, whole process: joint targets, pose targets with seeds, a path.

A simulated robot is calibrated from 60 laser-tracker rows (the report is
the CALIBRATION); then 10,000 random joint targets inside the limits (away
from singularities, as a program is), the same targets' calibrated poses
with their seeds 0.02 rad off, and a smooth 10,000-row path with
``--seed-from previous``. Each is one ``pincal compensate`` process, timed from
start to exit (interpreter, imports, reading, solving, writing), the best
of 3 runs. Run by hand:

    .venv/bin/python benchmarks/compensation.py [--rows 10000] [--robot ur10|panda|kinova|fanuc_r2000ic_165f] [--no-path]
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import pincal
from pincal.report.document import report_dict

ENVIRONMENT = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}  # bytecode cached, as installed

PINCAL = str(Path(sys.executable).with_name("pincal"))
TOOLS = {"ur10": "tool0", "panda": "panda_link8", "kinova": "j2s6s200_end_effector",
         "fanuc_r2000ic_165f": "tool0"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=10_000)
    parser.add_argument("--robot", default="ur10", choices=sorted(TOOLS))
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--no-path", action="store_true", help="skip the path")
    parser.add_argument("--row-by-row", action="store_true",
                        help="also solve the path row by row in process (the anchor of the sweeps; slow on redundant arms)")
    args = parser.parse_args()
    robot = pincal.load_robot(args.robot, TOOLS[args.robot])
    rng = np.random.default_rng(0)
    truth = pincal.perturbed_truth(robot, rng)
    result = pincal.calibrate(robot, pincal.simulate_campaign(truth, 60, 10e-6, rng))
    targets = _regular(robot, args.rows, rng)
    poses = result.calibrated_robot().tool_poses(targets)
    path = _path(robot, args.rows, targets)
    path_poses = result.calibrated_robot().tool_poses(path)
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"pin {pin.__version__}, load average {os.getloadavg()[0]:.1f}")
    print(f"{args.robot}, {args.rows} rows, whole `pincal compensate` process, best of {args.runs}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        report = tmp / "report.json"
        report.write_text(json.dumps(report_dict(result)))
        cases = [
            ("joint targets", _write(tmp / "joints.csv", robot.joint_names, targets), []),
            ("pose targets, seed columns",
             _write(tmp / "poses.csv", robot.joint_names, targets + rng.normal(0, 0.02, targets.shape), poses), []),
            ("pose targets, a path (--seed-from previous)", _write(tmp / "path.csv", (), None, path_poses),
             ["--seed-from", "previous", "--start", ",".join(repr(float(v) + 0.01) for v in path[0])]),
        ]
        for label, targets_csv, extra in cases[:2] if args.no_path else cases:
            wall, cpu, reached = _best(report, targets_csv, tmp / "out.csv", extra, args.runs)
            print(f"  {label:42s}{wall:8.2f} s wall{cpu:8.2f} s CPU   {reached} of {args.rows} reached")
    _in_process(result, targets, poses, rng, path, path_poses, args)


def _in_process(result, targets, poses, rng, path, path_poses, args) -> None:
    """The floor: the solves alone in this process (CPU seconds); with --row-by-row the path's anchor too."""
    from pincal.use.compensation import _Chains, _path, compensate, solve_pose

    calibrated = result.calibrated_robot()
    seconds = []
    for solve in (lambda: compensate(calibrated, targets),
                  lambda: solve_pose(calibrated, poses, targets + rng.normal(0, 0.02, targets.shape)),
                  lambda: solve_pose(calibrated, path_poses, path[0] + 0.01, continuity=True)):
        start = time.process_time()
        solve()
        seconds.append(time.process_time() - start)
    print(f"  in process, the solves alone: {seconds[0]:.2f} / {seconds[1]:.2f} / {seconds[2]:.2f} s CPU")
    if args.row_by_row:
        chains = _Chains.of(calibrated)
        start = time.process_time()
        slow = _path(chains, path_poses, path[0] + 0.01, block=1)[0]
        slow_seconds = time.process_time() - start
        fast = _path(chains, path_poses, path[0] + 0.01)[0]
        print(f"  the path row by row (the anchor): {slow_seconds:.1f} s CPU, {slow_seconds / seconds[2]:.0f}x the "
              f"sweeps; their commands differ by {np.nanmax(np.abs(fast - slow)):.1e} rad at most")


def _regular(robot, count: int, rng) -> np.ndarray:
    """Random configurations inside the limits whose frame Jacobian's smallest singular value is >= 0.05."""
    keep = []
    while len(keep) < count:
        candidates = robot.random_joint_positions(count, rng, 0.05)
        keep.extend(candidates[_smallest_singular_values(robot, candidates) >= 0.05])
    return np.array(keep[:count])


def _smallest_singular_values(robot, joint_positions: np.ndarray) -> np.ndarray:
    model, data = robot.chain_model, robot.chain_model.createData()
    out = []
    for configuration in robot.configuration(joint_positions):
        pin.computeJointJacobians(model, data, configuration)
        pin.updateFramePlacements(model, data)
        jacobian = pin.getFrameJacobian(model, data, robot.tool_frame_id, pin.LOCAL_WORLD_ALIGNED)
        out.append(np.linalg.svd(jacobian, compute_uv=False)[-1])
    return np.array(out)


def _path(robot, count: int, centres: np.ndarray) -> np.ndarray:
    """A smooth closed path: every joint swings 0.3 rad around a centre, the first centre that stays regular."""
    phase = np.linspace(0.0, 2 * np.pi, count)[:, None] + np.arange(robot.n_joints)
    for centre in centres:
        path = centre + 0.3 * np.sin(phase)
        inside = all((path[:, k] >= j.lower).all() and (path[:, k] <= j.upper).all() for k, j in enumerate(robot.chain))
        if inside and _smallest_singular_values(robot, path[:: max(1, count // 100)]).min() >= 0.05:
            return path
    raise SystemExit("no regular path found")


def _write(path: Path, joint_names, joints, poses=None) -> Path:
    header, columns = list(joint_names), [] if joints is None else [joints]
    if poses is not None:
        quaternions = np.array([pin.Quaternion(p[:3, :3]).coeffs() for p in poses])
        header += ["x", "y", "z", "qx", "qy", "qz", "qw"]
        columns += [poses[:, :3, 3], quaternions]
    with path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(header)
        writer.writerows(np.hstack(columns).tolist())
    return path


def _best(report: Path, targets: Path, out: Path, extra: list[str], runs: int) -> tuple[float, float, int]:
    """Best wall time and best CPU time (user + system) of ``runs`` processes, and the rows written."""
    wall = cpu = np.inf
    for _ in range(runs):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        done = subprocess.run([PINCAL, "compensate", str(report), "--targets", str(targets), "--out", str(out),
                               "--quiet", *extra], capture_output=True, text=True, env=ENVIRONMENT)
        wall = min(wall, time.perf_counter() - start)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = min(cpu, after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
        if done.returncode not in (0, 1):
            raise SystemExit(done.stderr)
    with out.open() as stream:
        return wall, cpu, sum(1 for _ in stream) - 1


if __name__ == "__main__":
    main()
