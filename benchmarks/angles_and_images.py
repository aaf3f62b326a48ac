"""Figures of the theodolite and camera campaigns (tests/test_bearings.py, tests/test_images.py), printed.

For each arm and campaign: the held-out RMS of the tool point (bearings: marker 1; images: the tool-mounted
frame's origin) on 200 new configurations after a rigid fit, beside the same rows measured as 3D points at the
equivalent noise; the residual RMS in the instrument's unit; the Mahalanobis distance of the placements checked
in the tests (chi-square, 6 degrees of freedom: 22.5 at 99.9 %); the time of the fit.

    .venv/bin/python benchmarks/angles_and_images.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_bearings import _placement_mahalanobis  # noqa: E402
from test_campaigns import held_out  # noqa: E402
from test_images import NOISE, _mahalanobis, _origin_held_out, _points_reference  # noqa: E402

from pincal.fit.calibration import calibrate  # noqa: E402
from pincal.campaigns.theodolites import mean_range, scale_bar_truth, simulate_bearings, station_truths  # noqa: E402
from pincal.campaigns.cameras import (  # noqa: E402
    CELL_CAMERA, WRIST_CAMERA, board_truth, fixed_camera_truths, marker_body, simulate_fixed_cameras,
    simulate_wrist_camera,
)
from pincal.report.observations import observations_section  # noqa: E402
from pincal.measurements import MarkerDistance, PositionMeasurements  # noqa: E402
from pincal.measurements.bearing import ARCSEC  # noqa: E402
from pincal.measurements.image import checkerboard  # noqa: E402
from pincal.model.robot import load_robot  # noqa: E402
from pincal.campaigns.simulate import perturbed_truth  # noqa: E402


def _residuals(result) -> str:
    return ", ".join(f"{o['session'] or '-'} {o['rms_after']:.3g} {o['unit']}" for o in observations_section(result))


def theodolites(robot, seed: int) -> None:
    rng = np.random.default_rng(seed)
    truths = station_truths(scale_bar_truth(perturbed_truth(robot, rng), 1.0, 1, rng), 2, rng)
    models = simulate_bearings(truths, 60, 5 * ARCSEC, rng)
    start = time.perf_counter()
    result = calibrate(robot, models, known_distances=(MarkerDistance(1, 2, 1.0),))
    seconds = time.perf_counter() - start
    q = models[0].joint_positions
    equivalent = 5 * ARCSEC * mean_range(truths, q)
    points = [PositionMeasurements(q, t.measure(q, equivalent, rng), equivalent, session=f"st{k + 1}")
              for k, t in enumerate(truths)]
    reference = held_out(robot, truths[0], calibrate(robot, points), 0, "st1")
    unscaled = calibrate(robot, models)
    print(f"  (a) theodolites + 1 m bar: held-out {held_out(robot, truths[0], result, 0, 'st1') * 1e6:.1f} um "
          f"(3D points at {equivalent * 1e6:.0f} um: {reference * 1e6:.1f} um); residuals {_residuals(result)}; "
          f"station 2 Mahalanobis {_placement_mahalanobis(result, truths):.1f}; {seconds:.1f} s; without the bar: "
          f"scale observable {unscaled.scale_observable}, held-out {held_out(robot, truths[0], unscaled, 0, 'st1') * 1e6:.0f} "
          f"um ({held_out(robot, truths[0], unscaled, 0, 'st1', scale=True) * 1e6:.1f} um with the scale fitted)")


def fixed_cameras(robot, seed: int) -> None:
    rng = np.random.default_rng(seed)
    layout = marker_body(rng)
    truths = fixed_camera_truths(perturbed_truth(robot, rng), 2, rng, layout)
    models = simulate_fixed_cameras(truths, layout, CELL_CAMERA, 40, NOISE, rng)
    start = time.perf_counter()
    result = calibrate(robot, models)
    seconds = time.perf_counter() - start
    reference = _points_reference(robot, models, truths, CELL_CAMERA)
    true = truths[1].base * truths[0].base.inverse()

    def relative(phi):
        one, two = (result.param.session(f"cam{k}") for k in (1, 2))
        placed = two.param.base_placement(two.local(phi)) * one.param.base_placement(one.local(phi)).inverse()
        return pin.log6(true.inverse() * placed).vector

    errors = [_origin_held_out(robot, result, truths[k], f"cam{k + 1}") * 1e6 for k in (0, 1)]
    print(f"  (b) two fixed cameras: held-out {errors[0]:.0f} / {errors[1]:.0f} um (3D points: {reference * 1e6:.0f} um); "
          f"residuals {_residuals(result)}; camera 2 Mahalanobis {_mahalanobis(result, relative):.1f}; {seconds:.1f} s")


def wrist_camera(robot, seed: int) -> None:
    rng = np.random.default_rng(seed)
    truth = board_truth(perturbed_truth(robot, rng), rng)
    model = simulate_wrist_camera(truth, checkerboard(9, 6, 0.03), WRIST_CAMERA, 40, NOISE, rng)
    start = time.perf_counter()
    result = calibrate(robot, model)
    seconds = time.perf_counter() - start
    reference = _points_reference(robot, [model], [truth], WRIST_CAMERA)
    hand_eye = result.param.tool_placement(result.phi).inverse() * truth.tool_placement
    print(f"  (c) wrist camera, 9x6 board: held-out {_origin_held_out(robot, result, truth, None) * 1e6:.0f} um "
          f"(3D points: {reference * 1e6:.0f} um); residuals {_residuals(result)}; camera in tool off the truth by "
          f"{np.linalg.norm(hand_eye.translation) * 1e3:.2f} mm, {np.linalg.norm(pin.log3(hand_eye.rotation)) * 1e3:.2f} "
          f"mrad (merged in part with the last joint); {seconds:.1f} s")


if __name__ == "__main__":
    for name, tool in (("ur10", "tool0"), ("panda", "panda_link8")):
        robot = load_robot(name, tool)
        print(name)
        theodolites(robot, 3)
        fixed_cameras(robot, 3)
        wrist_camera(robot, 3)
