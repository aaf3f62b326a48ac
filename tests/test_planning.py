"""Pose planning: chosen configurations identify better than random ones, inside limits and collision-free."""

import sys

import numpy as np
import pytest

from pincal.fit.calibration import calibrate
from pincal.model.collision import self_collision
from pincal.errors import PincalError
from pincal.measurements import PositionMeasurements
from pincal.campaigns.planning import Workspace, plan
from pincal.fit.result import predict_points
from pincal.campaigns.simulate import perturbed_truth


@pytest.fixture(scope="module")
def ur5_plan(robots):
    robot = robots("ur5", "tool0")
    checker = self_collision(robot)
    return robot, checker, plan(robot, 20, n_candidates=5000, collision=checker, seed=0)


def test_planned_poses_beat_random_ones(ur5_plan):
    """ur5, 20 poses, 20 um noise: median held-out error at least 20% below random poses' (20 truths)."""
    robot, _, chosen = ur5_plan
    planned, random = [], []
    for seed in range(20):
        rng = np.random.default_rng(200 + seed)
        truth = perturbed_truth(robot, rng)
        new = robot.random_joint_positions(300, rng, 0.05)
        for joint_positions, store in [(chosen.joint_positions, planned), (robot.random_joint_positions(20, rng, 0.05), random)]:
            data = PositionMeasurements(joint_positions, truth.measure(joint_positions, 20e-6, rng), 20e-6)
            result = calibrate(robot, data)
            store.append(np.sqrt(np.mean(np.sum((result.predict(new) - truth.measure(new)) ** 2, axis=-1))))
    assert np.median(planned) <= 0.8 * np.median(random), (np.median(planned), np.median(random))
    assert chosen.predicted_accuracy == pytest.approx(np.median(planned), rel=0.35)


def test_planned_poses_inside_limits_and_free(ur5_plan):
    robot, checker, chosen = ur5_plan
    lower = np.array([j.lower for j in robot.chain])
    upper = np.array([j.upper for j in robot.chain])
    assert np.all(chosen.joint_positions >= lower) and np.all(chosen.joint_positions <= upper)
    assert checker.is_free(chosen.joint_positions).all()
    assert len({tuple(q) for q in chosen.joint_positions}) == 20
    counts = [k for k, _ in chosen.curve]
    accuracies = [a for _, a in chosen.curve]
    assert counts[-1] == 20 and all(a >= b for a, b in zip(accuracies, accuracies[1:]))


def test_workspace_constraints(robots):
    robot = robots("panda", "panda_link8")
    workspace = Workspace(floor=0.2, box_min=np.array([-0.8, -0.8, -1.0]), box_max=np.array([0.8, 0.8, 2.0]))
    chosen = plan(robot, 25, n_candidates=800, workspace=workspace, seed=1)
    from pincal.campaigns.planning import _nominal_problem

    param, phi = _nominal_problem(robot, "position", 1, np.random.default_rng(1))
    points = predict_points(param, phi, chosen.joint_positions)[:, 0]
    assert workspace.contains(points).all()


@pytest.mark.parametrize("criterion, measure", [("O2", "position"), ("O1", "pose")])
def test_other_criteria_and_poses(robots, criterion, measure):
    robot = robots("ur10", "tool0")
    chosen = plan(robot, 12, n_candidates=300, criterion=criterion, measure=measure, seed=2)
    assert chosen.joint_positions.shape == (12, 6) and chosen.indices.o2 > 1e-6
    assert len({tuple(q) for q in chosen.joint_positions}) == 12  # no candidate chosen twice


def test_planning_errors(robots):
    robot = robots("ur10", "tool0")
    with pytest.raises(PincalError, match="plan more configurations"):
        plan(robot, 5, n_candidates=200)
    with pytest.raises(PincalError, match="unknown criterion"):
        plan(robot, 20, criterion="O9")
    with pytest.raises(PincalError, match="no candidate"):
        plan(robot, 20, n_candidates=200, workspace=Workspace(floor=50.0))


def test_plan_command(tmp_path, capsys, monkeypatch):
    import json

    from pincal.cli import main
    from pincal.io.measurements_csv import read_measurements
    from pincal.model.robot import load_robot

    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)  # progress is printed for a terminal
    assert main(["plan", "ur10", "--n", "15", "--out", str(tmp_path / "p.csv"), "--candidates", "400",
                 "--report", str(tmp_path / "p.json")]) == 0
    table = read_measurements(tmp_path / "p.csv", load_robot("ur10").joint_names)
    assert table.n_rows == 15 and np.isnan(table.points).all()
    report = json.loads((tmp_path / "p.json").read_text())
    assert report["identifiable_parameters"] == 27 and report["accuracy_curve"][-1]["configurations"] == 15
    out, err = capsys.readouterr()
    header = float(out.split("noise): ")[1].split(" mm")[0])
    last_row = float(out.strip().splitlines()[-1].split()[1])
    assert out.strip().splitlines()[-1].split()[0] == "15" and header == last_row  # header and table agree
    assert "plan: candidates: 400 of 400 found" in err and "plan: exchange pass 1 of at most 5" in err
    assert main(["plan", "ur10", "--n", "15", "--out", str(tmp_path / "q.csv"), "--box", "1,2"]) == 2
    assert not (tmp_path / "q.csv").exists()


@pytest.mark.parametrize("markers", [1, 3])
def test_accuracy_curve_falls_and_ends_at_the_plan(robots, markers):
    """The curve's counts are nested prefixes of the plan, from the first that identifies every parameter."""
    robot = robots("panda", "panda_link8")
    messages = []
    chosen = plan(robot, 14, n_candidates=300, n_markers=markers, seed=3, progress=messages.append)
    counts, accuracies = zip(*chosen.curve)
    assert counts[-1] == 14 and accuracies[-1] == chosen.predicted_accuracy
    assert all(a >= b for a, b in zip(accuracies, accuracies[1:])), accuracies
    from pincal.campaigns.planning import _nominal_problem, _scaled_blocks

    param, phi = _nominal_problem(robot, "position", markers, np.random.default_rng(3))
    blocks, free, _ = _scaled_blocks(param, phi, chosen.joint_positions, "position")
    first = blocks[: counts[0]].reshape(-1, blocks.shape[2])
    fewer = blocks[: counts[0] - 1].reshape(-1, blocks.shape[2])
    assert np.linalg.matrix_rank(first) == free.sum() > np.linalg.matrix_rank(fewer)
    assert any(m.startswith("choosing 14 of 300 candidates") for m in messages)
