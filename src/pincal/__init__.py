"""pincal: kinematic calibration of robot arms on Pinocchio.

A notebook session::

    import pincal
    robot = pincal.load_robot("ur10", tool_frame="tool0")
    data = pincal.read_measurements("tracker.csv", robot.joint_names)
    result = pincal.calibrate(robot, pincal.PositionMeasurements(data.joint_positions, data.points))
    print(result.rms_before, result.rms_after)
    result.write_urdf("ur10_calibrated.urdf")

Names are imported lazily, so that ``pincal --help`` starts instantly.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "load_robot": "pincal.robot",
    "Robot": "pincal.robot",
    "parametrise": "pincal.parametrisation",
    "Parametrisation": "pincal.parametrisation",
    "PositionMeasurements": "pincal.measurements",
    "PoseMeasurements": "pincal.measurements",
    "FixedPoints": "pincal.measurements",
    "BallBar": "pincal.measurements",
    "PointDistance": "pincal.measurements",
    "calibrate": "pincal.calibration",
    "Stage": "pincal.calibration",
    "CalibrationResult": "pincal.result",
    "SolverOptions": "pincal.solver",
    "identify": "pincal.identifiability",
    "read_measurements": "pincal.io.measurements_csv",
    "write_measurements": "pincal.io.measurements_csv",
    "perturbed_truth": "pincal.simulate",
    "simulate_campaign": "pincal.simulate",
    "Perturbation": "pincal.simulate",
    "PincalError": "pincal.errors",
    "Harmonic": "pincal.joint_errors",
    "Compliance": "pincal.joint_errors",
    "Payload": "pincal.joint_errors",
    "select_model": "pincal.model_selection",
    "identify_dynamics": "pincal.dynamics.identification",
    "read_recording": "pincal.dynamics.recording_csv",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'pincal' has no attribute '{name}'")
    return getattr(importlib.import_module(module), name)
