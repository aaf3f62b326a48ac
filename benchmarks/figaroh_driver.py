"""FIGAROH's side of benchmarks/vs_figaroh.py: runs inside FIGAROH's own venv, not pincal's.

    /tmp/fvenv/bin/python benchmarks/figaroh_driver.py JOB.json RESULT.json

JOB.json (written by vs_figaroh.py) names the URDF, the directories its
``package://`` files are found in, the tool frame, the chain joints, the
number of markers, whether orientations are measured and, per fit, a
training CSV in FIGAROH's layout (``x1, y1, z1[, phix1, phiy1, phiz1], ...``
and one column per joint) and the held-out joint readings.

Each fit is FIGAROH's own pipeline through its public API: a unified YAML
config (``full_params``, unknown base and marker frames), ``BaseCalibration``
with its default cost function (SE3 log-map residuals weighted 1/1 mm and
1/0.01 rad), ``initialize()`` and ``solve()`` with its defaults
(Levenberg-Marquardt, up to three fits with outlier exclusion at 50 mm).
RESULT.json gets, per fit, the seconds of ``initialize()`` + ``solve()``,
the number of parameters, the cost-function evaluations, whether the solver
converged, how many samples it excluded as outliers, and the predicted marker positions (N, K, 3) [m] in the
measurement frame at the held-out readings (``calc_updated_fkm``); or the
error that stopped the fit.
"""

from __future__ import annotations

import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import yaml
from figaroh.calibration import BaseCalibration
from figaroh.calibration.calibration_tools import calc_updated_fkm
from figaroh.tools.load_robot import load_robot


class CountingCalibration(BaseCalibration):
    """``BaseCalibration`` with its default cost function, counting the evaluations."""

    evaluations = 0

    def cost_function(self, var: np.ndarray) -> np.ndarray:
        self.evaluations += 1
        return super().cost_function(var)


def write_config(path: Path, job: dict, data_file: str) -> None:
    """FIGAROH's unified calibration config for one training CSV."""
    dof = [True, True, True] + [job["orientation"]] * 3
    config = {
        "robot": {"name": job["robot"], "properties": {"joints": {"active_joints": job["joints"]}}},
        "tasks": {
            "calibration": {
                "enabled": True,
                "type": "kinematic_calibration",
                "parameters": {"calibration_level": "full_params", "include_non_geometric": False},
                "kinematics": {"base_frame": "universe", "tool_frame": job["tool_frame"]},
                "measurements": {
                    "markers": [{"name": f"marker{k + 1}", "measurable_dof": dof} for k in range(job["markers"])]
                },
                "data": {"source_file": data_file},
            }
        },
    }
    path.write_text(yaml.safe_dump(config, sort_keys=False))


def full_configurations(calibration: BaseCalibration, joint_names: list[str], readings: np.ndarray) -> np.ndarray:
    """(N, nq) configurations of FIGAROH's model: the readings on the named joints, ``q0`` elsewhere."""
    model = calibration.model
    q = np.tile(np.asarray(calibration.calib_config["q0"], dtype=float), (len(readings), 1))
    for k, name in enumerate(joint_names):
        q[:, model.joints[model.getJointId(name)].idx_q] = readings[:, k]
    return q


def predict(calibration: BaseCalibration, joint_names: list[str], readings: np.ndarray) -> np.ndarray:
    """(N, K, 3) marker positions in the measurement frame predicted by the calibrated model."""
    config = calibration.calib_config
    q = full_configurations(calibration, joint_names, readings)
    flat = calc_updated_fkm(
        calibration.model, calibration.data, calibration.LM_result.x, q, dict(config, NbSample=len(q))
    )
    # Marker-major, then measured component, then sample; x, y, z come first.
    return flat.reshape(config["NbMarkers"], config["calibration_index"], len(q))[:, :3].transpose(2, 0, 1)


def run_fit(robot, job: dict, fit: dict, config_path: Path) -> dict:
    """One FIGAROH calibration on a training CSV, timed, with its held-out predictions."""
    write_config(config_path, job, fit["data"])
    calibration = CountingCalibration(robot, str(config_path))
    # Not read from the YAML: the examples set them on the config dict.
    calibration.calib_config["known_baseframe"] = False
    calibration.calib_config["known_tipframe"] = False
    start = time.perf_counter()
    calibration.initialize()
    result = calibration.solve(enable_logging=False)
    seconds = time.perf_counter() - start
    return {
        "seconds": seconds,
        "parameters": len(result.x),
        "evaluations": calibration.evaluations,
        "converged": bool(result.success),
        "excluded": len(calibration.outlier_indices),
        "predictions": predict(calibration, job["joints"], np.array(fit["test_joints"], ndmin=2)).tolist(),
    }


def main() -> None:
    job_path, result_path = map(Path, sys.argv[1:3])
    job = json.loads(job_path.read_text())
    # The default cost function is used on purpose; FIGAROH warns that it is generic.
    warnings.filterwarnings("ignore", message="Using default cost function")
    robot = load_robot(job["urdf"], package_dirs=job["package_dirs"])
    fits = []
    for i, fit in enumerate(job["fits"]):
        try:
            fits.append(run_fit(robot, job, fit, job_path.with_name(f"config_{i}.yaml")))
        except Exception as error:  # noqa: BLE001 - whatever stops FIGAROH is reported, the next fit runs
            fits.append({"error": f"{type(error).__name__}: {error}"})
    result_path.write_text(json.dumps({"fits": fits}))


if __name__ == "__main__":
    main()
