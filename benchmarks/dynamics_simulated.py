"""Dynamic identification on simulated truths: recovery of the base parameters and held-out torques.

    .venv/bin/python benchmarks/dynamics_simulated.py [--seeds 1 2 3] [--arms ur10 panda kinova]

Per arm and seed: a physically consistent truth near the URDF (pincal.dynamics.simulation: inertials,
friction, rotor inertia, offsets), 30 s of a random Fourier trajectory at 100 Hz for training and 15 s of
another (clock jittering by 20%) held out, 0.2 N m torque noise. Printed: the held-out RMS of the
identified model over the noise (1 = at the noise; worst joint), the base parameters' errors over their
standard deviations (z: share within 3, largest, RMS; least squares and the consistent fit), and on
short weakly exciting data (3 s, small slow motion, 1 N m noise) whether plain least squares' bodies are
physically consistent and the default fit's are.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import numpy as np  # noqa: E402

import pincal  # noqa: E402
from pincal.dynamics.consistent import is_consistent  # noqa: E402
from pincal.dynamics.identification import Settings  # noqa: E402
from pincal.dynamics.simulation import perturbed_dynamics, simulate_torques  # noqa: E402
from pincal.dynamics.trajectory import fourier_trajectory  # noqa: E402

ARMS = {"ur10": "tool0", "panda": "panda_link8", "kinova": "j2s6s200_end_effector", "xarm7": "link7",
        "tiago": "arm_tool_link"}
NOISE = 0.2


def case(name: str, seed: int) -> str:
    robot = pincal.load_robot(name, ARMS[name])
    rng = np.random.default_rng(seed)
    truth = perturbed_dynamics(robot, rng)
    train = simulate_torques(truth, fourier_trajectory(robot, 30.0, rng), 100.0, NOISE, rng)
    held = simulate_torques(truth, fourier_trajectory(robot, 15.0, rng), 100.0, NOISE, rng, jitter=0.2)
    result = pincal.identify_dynamics(robot, train, held_out=held)
    ls = result.least_squares
    ratio = np.array([s.rms["identified"] / NOISE for s in result.validation.joints])
    weak = simulate_torques(truth, fourier_trajectory(robot, 3.0, rng, harmonics=2, period=3.0, margin=0.45),
                            100.0, 1.0, rng)
    short = pincal.identify_dynamics(robot, weak, held_out=held, settings=Settings(prior_weight=1.0))
    ls_ok = is_consistent(short.regressor, short.least_squares.theta)
    return (f"  {name:7s} {seed:4d}  held-out/noise {ratio.mean():.3f} (worst {ratio.max():.3f})  "
            f"base {ls.base.n_base:3d}: {recovery(result, truth)}  "
            f"| weak data: LS bodies consistent {int(ls_ok.sum())}/{len(ls_ok)}, "
            f"default {int(short.consistent_bodies.sum())}/{len(ls_ok)}")


def recovery(result, truth) -> str:
    """The identified base parameters against the truth's, in least squares' standard deviations (z: share
    within 3, largest, RMS) and along every direction (the Mahalanobis length per parameter, 1 where the whole
    covariance holds); least squares, then the physically consistent fit."""
    ls = result.least_squares
    truth_base = ls.base.values(truth.theta)
    error = ls.values - truth_base
    z = error / ls.std
    zc = (ls.base.values(result.theta) - truth_base) / ls.std
    length = error @ np.linalg.solve(ls.covariance, error) / len(error)
    return (f"LS z within 3: {np.mean(np.abs(z) <= 3):.0%}, max {np.abs(z).max():.2f}, RMS {np.sqrt(np.mean(z**2)):.2f}, "
            f"Mahalanobis per parameter {length:.2f}; consistent fit: within 3: {np.mean(np.abs(zc) <= 3):.0%}, max "
            f"{np.abs(zc).max():.2f}, RMS {np.sqrt(np.mean(zc**2)):.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", nargs="*", type=int, default=[1, 2, 3])
    parser.add_argument("--arms", nargs="*", default=["ur10", "panda", "kinova"])
    args = parser.parse_args()
    print("simulated truths, 0.2 N m torque noise (arm, seed)")
    for name in args.arms:
        for seed in args.seeds:
            print(case(name, seed), flush=True)


if __name__ == "__main__":
    main()
