"""The two real recordings on FIGAROH's splits: held-out torques at or below FIGAROH's physically consistent
fit on every scored joint (TX40 joints 1-4: at least 30% below). The full table, with FIGAROH's other figures
and a plain least-squares reference: benchmarks/dynamics_real.py."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import pincal
from conftest import DATA, REPO, SHARED_DATA
from pincal.dynamics.recording_files import parse_recording_argument, read_recording_argument
from pincal.dynamics.transmission import parse_transmission

sys.path.insert(0, str(REPO / "tools"))
from convert_tx40_dynamics import HELD_OUT, OPTIONS, TRAIN, tx40_csv  # noqa: E402

#: FIGAROH's physically consistent fit, held out (../shared/data/dynamics/README.md).
FIGAROH_TIAGO = {"torso_lift_joint": 0.29, "arm_1_joint": 1.32, "arm_2_joint": 2.51, "arm_3_joint": 1.33,
                 "arm_4_joint": 1.51}
FIGAROH_TX40 = {"joint_1": 6.40, "joint_2": 8.21, "joint_3": 4.13, "joint_4": 1.72, "joint_5": 2.71, "joint_6": 1.73}


def test_tiago_held_out_beats_figaroh_on_every_scored_joint():
    robot = pincal.load_robot(DATA / "tiago_48_hey5.urdf", "arm_tool_link")
    recording = pincal.read_recording(DATA / "tiago_dynamics.csv", robot)
    result = pincal.identify_dynamics(robot, recording.rows(921, 4149), held_out=recording.rows(4736, 6791))
    scores = {s.joint: s for s in result.validation.joints}
    assert set(scores) == set(FIGAROH_TIAGO)  # arm_5..7: zero on ~90% of the samples, named and not scored
    for joint, figaroh in FIGAROH_TIAGO.items():
        assert scores[joint].rms_filtered["identified"] <= figaroh, (joint, scores[joint].rms_filtered)
        if joint != "torso_lift_joint":  # against the raw torque too (the torso's holds 0.22 N above the cut-off)
            assert scores[joint].rms["identified"] <= figaroh, (joint, scores[joint].rms)
    assert result.consistent_bodies.all() and not result.worse_than_nominal
    lag = [c for s in result.recordings if s.checks for c in s.checks.checks if c.kind == "velocity-lag"]
    assert lag and "0.1" in lag[0].text  # the controller's filtered velocity estimate lags the positions


def test_tx40_held_out_is_30_percent_below_figaroh_on_joints_1_to_4(tmp_path):
    source = SHARED_DATA / "dynamics" / "staubli_tx40"
    if not (source / "pos_read_data.csv").is_file():
        pytest.skip(f"the TX40 recording is not shipped; no copy in {source}")
    (tmp_path / "tx40.csv").write_bytes(tx40_csv(source))
    robot = pincal.load_robot(source / "tx40_mdh_modified.urdf", "tool0")
    values = dict(zip(OPTIONS[1::2], OPTIONS[2::2]))
    transmission = parse_transmission(robot.joint_names, values["--gear-ratios"], [values["--coupling"]],
                                      values["--drive-gains"], values["--position-offsets"], True)
    train, held = (read_recording_argument(parse_recording_argument(f"{tmp_path / 'tx40.csv'}:rows={a}-{b},rate=5000"),
                                           transmission, None) for a, b in (TRAIN, HELD_OUT))
    result = pincal.identify_dynamics(robot, train, held_out=held, transmission=transmission)
    for score in result.validation.joints:
        bound = FIGAROH_TX40[score.joint] * (0.7 if score.joint in ("joint_1", "joint_2", "joint_3", "joint_4") else 1)
        assert score.rms["identified"] <= bound and score.rms_filtered["identified"] <= bound, (score.joint, bound)
    # the coupled wrist: motor 6's friction acts on joints 5 and 6
    column = result.regressor.names.index("joint_6.viscous")
    assert np.count_nonzero(result.regressor.transmission.gear[5]) == 2 and result.theta[column] >= 0
