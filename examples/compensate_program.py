"""Compensate a nominal UR10 program for its calibration, and check it on the simulated true robot.

A controller that moves by its own nominal model is sent corrected joint
commands; the laser tracker that calibrated the robot then sees the tool
where the nominal model (placed where the calibration puts the robot base)
says it should be. Run:

    .venv/bin/python examples/compensate_program.py [OUT_DIR]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

import pincal
from pincal.report.document import report_dict

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/compensation")
out.mkdir(parents=True, exist_ok=True)
robot = pincal.load_robot("ur10", "tool0")
rng = np.random.default_rng(0)
truth = pincal.perturbed_truth(robot, rng)  # the real robot, unknown to the calibration
result = pincal.calibrate(robot, pincal.simulate_campaign(truth, 60, 10e-6, rng))
report = out / "ur10_report.json"
report.write_text(json.dumps(report_dict(result), indent=2))  # the CALIBRATION of `pincal compensate`

# A program taught on the nominal model: a sweep of the shoulder, elbow up, wrist down.
program = np.array([0.0, -1.2, 1.4, -1.8, -1.57, 0.0]) + np.linspace(-0.6, 0.6, 50)[:, None] * [1, 0.2, -0.3, 0.1, 0, 1]
compensation = result.compensate(program)
print(f"{compensation.reached.sum()} of {len(program)} targets compensated; largest correction "
      f"{np.abs(compensation.corrections).max() * 1e3:.3f} mrad")

# What the tracker sees: the marker where the nominal model, placed by the calibrated base, puts it.
nominal = result.calibrated_robot().tool_poses(program, calibrated=False)
base, point = result.base_placement, result.tool_points[0]
wanted = (nominal[:, :3, :3] @ point + nominal[:, :3, 3]) @ base.rotation.T + base.translation
before = np.linalg.norm(truth.measure(program)[:, 0] - wanted, axis=1)
after = np.linalg.norm(truth.measure(compensation.commands)[:, 0] - wanted, axis=1)
print(f"marker off its nominal target on the true robot: {before.mean() * 1e3:.3f} mm sent as taught, "
      f"{after.mean() * 1e3:.4f} mm compensated (the calibration's own error)")
