"""A calibration table: the arm touches three unknown faces of a table, plus six reference holes.

Plane contacts carry no coordinates, so the faces are estimated with the arm;
the six holes, whose positions in the table frame are known, fix the frame
and the scale. From the contacts alone pincal says that the scale cannot be
known, and keeps the nominal one. Simulated (UR10, 10 um contacts).

Run: .venv/bin/python examples/calibration_table.py [OUT_DIR]
"""

import sys
from pathlib import Path

import numpy as np

import pincal
from pincal.campaigns.simulate import simulate_plane_contacts, table_planes


def main(out_dir: Path) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    robot = pincal.load_robot("ur10")
    rng = np.random.default_rng(1)
    truth = pincal.perturbed_truth(robot, rng)
    faces = table_planes(truth, rng)  # three orthogonal faces, unknown to the calibration
    contacts = simulate_plane_contacts(truth, faces, contacts_per_plane=25, noise=10e-6, rng=rng)
    holes = pincal.simulate_campaign(truth, n_rows=6, noise=10e-6, rng=rng)

    new = robot.random_joint_positions(300, rng, margin=0.05)
    for label, data in [("contacts + 6 holes", [contacts, holes]), ("contacts only", contacts)]:
        result = pincal.calibrate(robot, data)
        error = np.linalg.norm(result.predict(new) - truth.measure(new), axis=-1)
        scale = "observable" if result.scale_observable else "NOT observable (nominal scale kept)"
        print(f"{label:20s} contacts fitted to {result.rms_after * 1e6:5.1f} um; scale {scale}")
        if result.scale_observable:
            print(f"{'':20s} new configurations in the table frame: {np.sqrt(np.mean(error**2)) * 1e6:.1f} um RMS")
            result.write_urdf(out_dir / "ur10_table_calibrated.urdf")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out/example_table"))
