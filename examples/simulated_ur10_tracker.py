"""Calibrate a simulated UR10 measured by a laser tracker, and check it on new configurations.

Run: .venv/bin/python examples/simulated_ur10_tracker.py [OUT_DIR]
"""

import sys
from pathlib import Path

import numpy as np

import pincal


def main(out_dir: Path) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    robot = pincal.load_robot("ur10", tool_frame="tool0")
    rng = np.random.default_rng(7)
    truth = pincal.perturbed_truth(robot, rng)  # the "real" robot: 0.5 mm / 3 mrad per joint, 1 mrad offsets
    data = pincal.simulate_campaign(truth, n_rows=60, noise=20e-6, rng=rng)

    result = pincal.calibrate(robot, data)
    result.write_urdf(out_dir / "ur10_calibrated.urdf")

    new = robot.random_joint_positions(200, rng, margin=0.05)
    error = np.linalg.norm(result.predict(new) - truth.measure(new), axis=-1)
    print(f"fit: {result.rms_before * 1e3:.3f} mm -> {result.rms_after * 1e6:.1f} um RMS on {data.n_rows} rows")
    print(f"new configurations: {np.sqrt(np.mean(error**2)) * 1e6:.1f} um RMS")
    # An origin's rotation about its own joint axis is indistinguishable from an
    # encoder offset, so these are the effective offsets, not the truth's own.
    for row in result.parameter_table():
        if row["name"].endswith(".offset") and row["identifiable"]:
            print(f"  {row['name']:28s} {row['value'] * 1e3:+.3f} +- {row['std'] * 1e3:.3f} mrad")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out/example_ur10"))
