"""pincal: kinematic calibration of robot arms on Pinocchio.

A notebook session::

    import pincal
    robot = pincal.load_robot("ur10", tool_frame="tool0")
    data = pincal.read_measurements("tracker.csv", robot.joint_names)
    result = pincal.calibrate(robot, pincal.PositionMeasurements(data.joint_positions, data.points))
    print(result.rms_before, result.rms_after)
    result.write_urdf("ur10_calibrated.urdf")

Names are imported lazily, so that ``pincal --help`` starts instantly. The
package is laid out by stage (``model``, ``measurements``, ``fit``, ``use``,
``campaigns``, ``ur``, ``io``, ``report``, ``cli``): see docs/architecture.md.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "load_robot": "pincal.model.robot",
    "Robot": "pincal.model.robot",
    "parametrise": "pincal.model.parametrisation",
    "Parametrisation": "pincal.model.parametrisation",
    "PositionMeasurements": "pincal.measurements",
    "PoseMeasurements": "pincal.measurements",
    "FixedPoints": "pincal.measurements",
    "BallBar": "pincal.measurements",
    "PointDistance": "pincal.measurements",
    "calibrate": "pincal.fit.calibration",
    "Stage": "pincal.fit.stages",
    "CalibrationResult": "pincal.fit.result",
    "SolverOptions": "pincal.fit.solver",
    "identify": "pincal.fit.identifiability",
    "read_measurements": "pincal.io.measurements_csv",
    "write_measurements": "pincal.io.measurements_csv",
    "perturbed_truth": "pincal.campaigns.simulate",
    "simulate_campaign": "pincal.campaigns.simulate",
    "Perturbation": "pincal.campaigns.simulate",
    "PincalError": "pincal.errors",
    "Harmonic": "pincal.model.joint_errors",
    "Compliance": "pincal.model.joint_errors",
    "Payload": "pincal.model.joint_errors",
    "select_model": "pincal.fit.model_selection",
    "cross_validate": "pincal.fit.validation",
    "held_out_alone": "pincal.fit.geometry_alone",
    "fit_base_and_tool": "pincal.fit.calibration",
    "simulate_pose_campaign": "pincal.campaigns.simulate",
    "session_truths": "pincal.campaigns.kinds",
    "simulate_sessions": "pincal.campaigns.kinds",
    "simulate_recording": "pincal.campaigns.simulate_recording",
    "write_bag": "pincal.io.bag_writer",
    "shipped_data": "pincal.io.shipped_data",
    "identify_dynamics": "pincal.dynamics.identification",
    "read_recording": "pincal.dynamics.recording_csv",
}

#: The one place of the version: the package's metadata is built from it (pyproject.toml reads it),
#: and the reports print it without importlib.metadata, which costs a command more than its small fits.
__version__ = "0.1.0"

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'pincal' has no attribute '{name}'")
    return getattr(importlib.import_module(module), name)
