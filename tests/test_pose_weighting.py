"""Pose rows' orientation weight: the estimate recovers the noise ratio; held-out error decides whether to use it."""

import json
from dataclasses import replace

import numpy as np
import pytest

from conftest import DATA
from pincal.fit.calibration import calibrate
from pincal.measurements import PositionMeasurements
from pincal.fit.model_selection import select_model
from pincal.fit.pose_weighting import estimate_lever, has_poses, reweighted, select_weighting
from pincal.campaigns.simulate import perturbed_truth, simulate_campaign, simulate_pose_campaign

ARMS = [("ur10", "tool0"), ("panda", "panda_link8")]
NOISE, ROTATION_NOISE = 50e-6, 2e-3  # [m], [rad]: a lever of 25 mm


@pytest.fixture(scope="module", params=ARMS, ids=[a for a, _ in ARMS])
def poses(request, robots):
    robot = robots(*request.param)
    rng = np.random.default_rng(3)
    data = simulate_pose_campaign(perturbed_truth(robot, rng), 60, NOISE, ROTATION_NOISE, rng)
    assert data.lever == pytest.approx(NOISE / ROTATION_NOISE)
    return robot, data


@pytest.mark.parametrize("stated", [0.1, 1.0, 10.0])
def test_the_estimated_lever_is_the_ratio_of_the_noises(poses, stated):
    robot, data = poses
    result, factor, position, orientation = estimate_lever(calibrate, robot, replace(data, lever=data.lever * stated))
    assert result.converged
    # The fitted parameters take their share of the scatter (about 40 of 360 residuals), of either kind.
    assert 0.8 < stated * factor < 1.1
    assert 0.8 * NOISE < position < NOISE and 0.9 * ROTATION_NOISE < orientation < 1.05 * ROTATION_NOISE


def test_held_out_error_decides(poses):
    """A lever ten times too long makes the fit trade positions for orientations: estimated wins clearly;
    a right one, or one that leaves orientations almost out, gains nothing worth the change."""
    robot, data = poses
    for stated, chosen in ((10.0, "estimated"), (1.0, "stated"), (0.1, "stated")):
        choice = select_weighting(robot, replace(data, lever=data.lever * stated))
        held = {s.name: s.rms_held_out for s in choice.scores}
        assert choice.chosen == chosen, held
        if chosen == "estimated":
            assert held["estimated"] < 0.8 * held["stated"]


def test_model_selection_fits_its_candidates_with_the_weighting_it_chose(poses):
    robot, data = poses
    wrong = replace(data, lever=data.lever * 10.0)
    selection = select_model(robot, wrong)
    assert selection.weighting.chosen == "estimated"
    levers = [m.lever for m in selection.result.problem.measurements]
    assert levers == [pytest.approx(wrong.lever * selection.weighting.lever_factor)]
    assert select_model(robot, wrong, weighting="stated").weighting is None
    assert select_model(robot, wrong, noise="stated").weighting is None  # a stated noise states the lever too
    with pytest.raises(ValueError, match="weighting must be"):
        select_weighting(robot, wrong, weighting="both")


def test_only_pose_rows_are_reweighted(robots):
    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(4)
    truth = perturbed_truth(robot, rng)
    points = simulate_campaign(truth, 20, 1e-5, rng)
    poses = simulate_pose_campaign(truth, 20, 1e-5, 1e-4, rng)
    assert not has_poses(points) and has_poses([points, poses])
    moved = reweighted([points, poses], 3.0)
    assert moved[0] is points and moved[1].lever == pytest.approx(3.0 * poses.lever)
    assert select_model(robot, PositionMeasurements(points.joint_positions, points.points, 1e-5)).weighting is None


def test_ur10_poses_on_the_command_line(capsys, tmp_path):
    """The shared UR10 pose set: the estimated weight predicts held-out rows 7% better, and the report says so."""
    from pincal.cli import main

    data = DATA / "ur10.csv"
    out = ["--out", str(tmp_path / "c.urdf"), "--report", str(tmp_path / "r.json")]
    assert main(["calibrate", "ur10", "--tool", "tool0", "--data", str(data), *out, "--html", str(tmp_path / "r.html")]) == 0
    report = json.loads((tmp_path / "r.json").read_text())
    assert "orientation weight</td><td>estimated: the levers x" in (tmp_path / "r.html").read_text()
    weighting = report["pose_weighting"]
    held = {c["weighting"]: c["rms_held_out"] for c in weighting["candidates"]}
    assert weighting["chosen"] == "estimated" and held["estimated"] < 0.95 * held["stated"]
    assert "orientation weight of pose rows: estimated" in capsys.readouterr().out
    for extra in (["--orientation-weight", "stated"], ["--noise", "1e-3"]):
        assert main(["calibrate", "ur10", "--tool", "tool0", "--data", str(data), *out, "--quiet", *extra]) == 0
        assert "pose_weighting" not in json.loads((tmp_path / "r.json").read_text())
