"""This tree's commands against another revision's, interleaved in one run: the same whole processes, run in turns.

On a shared, loaded machine a figure measured today cannot be compared with
one measured last week; the two revisions run in turns can. The other
revision's ``src/`` is taken with ``git archive`` into a temporary folder
and put first on ``PYTHONPATH`` (the same venv, the same data); each command
runs ``--repeat`` times per revision, in alternation, and the best wall and
CPU (user + system) of each are printed with their ratio and the load:

    .venv/bin/python benchmarks/against.py REV [--repeat 4]

The commands: ``pincal calibrate`` with defaults and with ``--model
geometric`` on every shared data set, on 1,000 simulated UR5 rows, and
``pincal compensate`` on 2,000 UR10 joint targets.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from real_data import SETS, locate  # noqa: E402

ENVIRONMENT = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
ENVIRONMENT["OPENBLAS_NUM_THREADS"] = "1"


def _run(argv: list[str], source: str) -> tuple[float, float]:
    environment = {**ENVIRONMENT, "PYTHONPATH": source}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "pincal", *argv], check=False, capture_output=True, env=environment)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime


def compare(label: str, argv: list[str], sources: dict[str, str], repeat: int) -> None:
    best = {name: [float("inf"), float("inf")] for name in sources}
    for name, source in sources.items():  # one run each first: bytecode caches written
        _run(argv, source)
    for _ in range(repeat):
        for name, source in sources.items():
            wall, cpu = _run(argv, source)
            best[name] = [min(best[name][0], wall), min(best[name][1], cpu)]
    (a, (aw, ac)), (b, (bw, bc)) = best.items()
    print(f"{label:34s} {a} {aw:6.2f} s wall {ac:5.2f} s CPU | {b} {bw:6.2f} s wall {bc:5.2f} s CPU | "
          f"CPU {b}/{a} {bc / ac:4.2f} | load {os.getloadavg()[0]:.1f}", flush=True)


def _inputs(folder: Path) -> tuple[Path, Path, Path]:
    """1,000 UR5 rows; a UR10 calibration report and 2,000 joint targets."""
    import numpy as np

    import pincal
    from pincal.io.measurements_csv import write_measurements
    from pincal.io.strict_json import strict_json
    from pincal.report.document import report_dict

    robot = pincal.load_robot("ur5")
    rng = np.random.default_rng(0)
    data = pincal.simulate_campaign(pincal.perturbed_truth(robot, rng), 1000, 20e-6, rng)
    write_measurements(folder / "ur5.csv", robot.joint_names, data.joint_positions, data.points)
    ur10 = pincal.load_robot("ur10", "tool0")
    result = pincal.calibrate(ur10, pincal.simulate_campaign(pincal.perturbed_truth(ur10, rng), 60, 1e-5, rng))
    (folder / "report.json").write_text(strict_json(report_dict(result)))
    targets = ur10.random_joint_positions(2000, rng, 0.2)
    lines = [",".join(ur10.joint_names)] + [",".join(map(repr, row)) for row in targets.tolist()]
    (folder / "targets.csv").write_text("\n".join(lines) + "\n")
    return folder / "ur5.csv", folder / "report.json", folder / "targets.csv"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("revision", help="the revision to compare with (a commit, branch or tag)")
    parser.add_argument("--repeat", type=int, default=4)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        archive = subprocess.run(["git", "-C", str(HERE.parent), "archive", args.revision, "src"], check=True,
                                 capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
        sources = {args.revision[:10]: str(folder / "src"), "this tree": str(HERE.parent / "src")}
        ur5, report, targets = _inputs(folder)
        out = ["--out", str(folder / "c.urdf"), "--report", str(folder / "r.json"), "--quiet"]
        print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; best of {args.repeat}, in turns")
        for name, robot, tool in SETS:
            path = locate(name)
            if path is None:
                continue
            for extra in ((), ("--model", "geometric")):
                label = f"calibrate {name} {' '.join(extra) or 'defaults'}"
                compare(label, ["calibrate", robot, "--data", str(path), "--tool", tool, *out, *extra], sources,
                        args.repeat)
        compare("calibrate 1,000 UR5 rows", ["calibrate", "ur5", "--data", str(ur5), "--noise", "2e-5", *out], sources,
                args.repeat)
        compare("compensate 2,000 UR10 targets", ["compensate", str(report), "--targets", str(targets), "--out",
                                                  str(folder / "o.csv"), "--quiet"], sources, args.repeat)


if __name__ == "__main__":
    main()
