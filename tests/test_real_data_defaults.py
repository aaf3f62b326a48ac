"""Every real data set with default settings: converged, few iterations, nothing refused.

The held-out figures (5-fold) are measured by benchmarks/real_data.py and
listed in README; this test holds what a default run must always do.
"""

import pytest

from pincal.fit.calibration import calibrate
from pincal.io.measurements_csv import read_measurements
from pincal.measurements.from_table import model_from_table
from pincal.fit.uncertainty import uncertainty
from conftest import DATA, SHARED_DATA
from pincal.fit.verdict import refusals

SETS = [("tiago.csv", "tiago", "wrist_ft_tool_link"), ("talos.csv", "talos", "gripper_left_base_link"),
        ("ur10.csv", "ur10", "tool0"), ("fr3.csv", "panda", "panda_link8"),
        ("fanuc.csv", "fanuc_r2000ic_165f", "tool0")]


@pytest.mark.parametrize("name, robot_name, tool", SETS, ids=[s[0] for s in SETS])
def test_defaults_converge_on_real_data(robots, name, robot_name, tool):
    path = DATA / name if (DATA / name).is_file() else SHARED_DATA / name  # fanuc.csv: not shipped (no licence)
    if not path.is_file():
        pytest.skip(f"{name} is not shipped (no licence) and not present in {SHARED_DATA}")
    robot = robots(robot_name, tool)
    measurements = model_from_table(read_measurements(path, robot.joint_names), 1e-5)
    result = calibrate(robot, measurements)
    assert result.converged and result.iterations <= 40, [(s.name, s.solver.message) for s in result.stages]
    predicted = uncertainty(result).predicted_rms
    assert 0 < predicted < result.rms_before and refusals(result, predicted) == []
    assert result.rms_after < 0.8 * result.rms_before
    # Parameters the data pins down less well than their tolerance are left to the prior: no std from the data.
    assert result.identifiability.weak or name != "talos.csv"
    for row in result.parameter_table():
        assert (row["std"] is None) == (not row["identifiable"]) and (row["std"] is None or row["std"] > 0), row
