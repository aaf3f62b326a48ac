"""Planning time against the number of markers, and the parts it spends it on (run by hand).

    .venv/bin/python benchmarks/planning.py [--robot panda] [--n 20] [--candidates 5000] [--markers 1 3]

Self-collision checking is included (the command's default). Each marker count
plans once; the figures printed are wall-clock seconds of that run.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np


def main() -> None:
    import pincal
    from pincal.model.collision import self_collision
    from pincal.campaigns.planning import plan

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="panda")
    parser.add_argument("--n", type=int, default=20)
    parser.add_argument("--candidates", type=int, default=5000)
    parser.add_argument("--markers", type=int, nargs="+", default=[1, 3])
    args = parser.parse_args()
    print(f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, numpy {np.__version__}")
    robot = pincal.load_robot(args.robot)
    collision = self_collision(robot)
    print(f"{args.robot}: {args.n} of {args.candidates} candidates, self-collision checked")
    print(f"{'markers':>8s} {'seconds':>8s} {'candidates s':>13s} {'predicted [um]':>15s}")
    for markers in args.markers:
        stamps = []
        start = time.perf_counter()

        def progress(text: str) -> None:
            if text.startswith("choosing"):
                stamps.append(time.perf_counter() - start)

        result = plan(robot, args.n, args.candidates, n_markers=markers, collision=collision, progress=progress)
        seconds = time.perf_counter() - start
        print(f"{markers:8d} {seconds:8.2f} {stamps[0]:13.2f} {result.predicted_accuracy * 1e6:15.2f}")


if __name__ == "__main__":
    main()
