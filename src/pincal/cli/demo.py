"""``pincal demo``: a simulated UR10 calibrated end to end with a laser tracker.

A "true" UR10 is drawn the way real ones differ from their URDF (0.5 mm and
3 mrad per joint origin, 1 mrad encoder offsets), measured at 60 random
configurations by a tracker 2.5 m away (20 um noise, one reflector on the
tool at an unknown point), calibrated, exported, and checked on 200 new
configurations against the truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

ROBOT, TOOL, ROWS, NOISE, HELD_OUT = "ur10", "tool0", 60, 20e-6, 200


FILES = ("ur10_calibrated.urdf", "report.json", "measurements.csv", "ur10_true.urdf", "errors.png")


def run_demo(out_dir: Path, seed: int = 0) -> bool:
    """Run the demo, write its files into ``out_dir`` (all of them, or none); True if the fit converged."""
    from pincal.fit.calibration import calibrate
    from pincal.io.measurements_csv import measurements_bytes
    from pincal.io.outputs import Outputs
    from pincal.report.document import report_json
    from pincal.fit.result import predict_points
    from pincal.model.robot import load_robot
    from pincal.campaigns.simulate import perturbed_truth, simulate_campaign

    with Outputs() as outputs:
        folder = outputs.folder(out_dir, FILES, "--out-dir")
        robot = load_robot(ROBOT, TOOL)
        rng = np.random.default_rng(seed)
        truth = perturbed_truth(robot, rng)
        campaign = simulate_campaign(truth, ROWS, NOISE, rng)
        result = calibrate(robot, campaign)

        held_out = robot.random_joint_positions(HELD_OUT, rng, margin=0.05)
        measured = truth.measure(held_out)
        after = np.linalg.norm(result.predict(held_out) - measured, axis=-1).ravel()
        nominal_fit = result.stages[0].solver.phi
        before = np.linalg.norm(predict_points(result.param, nominal_fit, held_out) - measured, axis=-1).ravel()

        outputs.write(folder / "measurements.csv",
                      measurements_bytes(robot.joint_names, campaign.joint_positions, campaign.points))
        outputs.write(folder / "ur10_true.urdf", robot.urdf.patched(truth.joint_origins()))
        outputs.write(folder / "ur10_calibrated.urdf", robot.urdf.patched(result.joint_origins()))
        outputs.write(folder / "report.json", report_json(result, {"robot": ROBOT, "tool": TOOL}).encode())
        outputs.write(folder / "errors.png", _figure(result, before, after))
        outputs.commit()

    rms = lambda e: float(np.sqrt(np.mean(e**2)))  # noqa: E731
    print(f"pincal demo: simulated {ROBOT}, {ROWS} rows, tracker noise {NOISE * 1e6:.0f} um, seed {seed}")
    print(f"  identifiable parameters  {result.identifiability.n_identifiable} of {result.param.size}")
    print(f"  iterations               {result.iterations} ({'converged' if result.converged else 'NOT converged'})")
    print("  RMS position error       nominal (best base/tool)   calibrated")
    print(f"    on the {ROWS} rows         {result.rms_before * 1e3:9.3f} mm      {result.rms_after * 1e6:9.1f} um")
    print(f"    on {HELD_OUT} new configs     {rms(before) * 1e3:9.3f} mm      {rms(after) * 1e6:9.1f} um")
    print(f"  max error on new configs {before.max() * 1e3:9.3f} mm      {after.max() * 1e6:9.1f} um")
    print(f"  wrote {out_dir}/: {' '.join(FILES)}")
    return result.converged


def _figure(result, before: np.ndarray, after: np.ndarray) -> bytes:
    """The demo's figure as PNG bytes."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (rows, hist) = plt.subplots(1, 2, figsize=(11, 4))
    train_before = np.linalg.norm(result.errors_before, axis=-1).ravel() * 1e3
    train_after = np.linalg.norm(result.errors_after, axis=-1).ravel() * 1e3
    index = np.arange(train_before.size)
    rows.plot(index, train_before, "o-", color="tab:red", label="nominal (best base/tool)")
    rows.plot(index, train_after, "o-", color="tab:blue", label="calibrated")
    rows.set(yscale="log", xlabel="measurement row", ylabel="position error [mm]", title="Error per row (fitted rows)")
    rows.legend()
    bins = np.geomspace(1e-3, max(before.max(), 1e-2) * 1e3, 40)
    hist.hist(before * 1e3, bins=bins, color="tab:red", alpha=0.6, label="nominal")
    hist.hist(after * 1e3, bins=bins, color="tab:blue", alpha=0.8, label="calibrated")
    hist.set(xscale="log", xlabel="position error [mm]", ylabel="configurations", title="Error on new configurations")
    hist.legend()
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    return buffer.getvalue()
