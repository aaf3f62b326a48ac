"""Exciting trajectories (issue 26): every limit kept at every instant, the path check's bound, identification on
simulated recordings of planned trajectories, the command's files, and identify --dynamics.

Heavier runs (the full time limit, 50 random trajectories) are in benchmarks/trajectory_planning.py.
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

import pincal
from pincal.campaigns.planning import Workspace
from pincal.campaigns.trajectory_design import design_trajectory
from pincal.campaigns.trajectory_limits import TrajectoryLimits, effort_limits
from pincal.cli import main
from pincal.dynamics.recording_csv import read_recording
from pincal.dynamics.simulation import perturbed_dynamics, simulate_torques
from pincal.dynamics.trajectory import fourier_trajectory, joint_limits, sampled_trajectory
from pincal.model.capsules import Capsules
from pincal.model.collision import self_collision
from pincal.model.convex_pieces import ConvexBounds
from pincal.model.path_collision import PathCollision

ARMS = {"ur10": "tool0", "panda": "panda_link8", "kinova": "j2s6s200_end_effector"}
NOISE = 0.2  # [N m]


@pytest.fixture(scope="module")
def checkers(robots):
    cache = {}

    def get(name):
        if name not in cache:
            robot = robots(name, ARMS[name])
            cache[name] = robot, PathCollision.of(self_collision(robot))
        return cache[name]

    return get


@pytest.fixture(scope="module")
def planned(checkers):
    """A 20-s plan per arm, with a short budget (the benchmark runs the default)."""
    cache = {}

    def get(name):
        if name not in cache:
            robot, path = checkers(name)
            limits = TrajectoryLimits(robot, joint_limits(robot, 0.05), effort_limits(robot), None, Workspace(), path)
            # a budget of evaluations, not of time: the plan, and what is asserted of it, the same on any machine
            cache[name] = limits, design_trajectory(limits, 20.0, 10.0, 5, 100.0, time_limit=600.0, random_count=4,
                                                    starts=1, seed=1, max_evaluations=800)
        return cache[name]

    return get


def _mesh_distances(robot, collision, joint_positions):
    """(N, P) coal's mesh distances of every checked pair."""
    model, geometry = robot.model, collision.geometry
    data, geometry_data = model.createData(), geometry.createData()
    out = []
    for q in robot.full_configuration(joint_positions):
        pin.computeDistances(model, data, geometry, geometry_data, q)
        out.append([r.min_distance for r in geometry_data.distanceResults])
    return np.array(out)


# ----------------------------------------------------------------------------- the path check's parts


@pytest.mark.parametrize("name", list(ARMS))
def test_capsules_and_convex_pieces_are_lower_bounds_of_mesh_distances(robots, name):
    robot = robots(name, ARMS[name])
    collision = self_collision(robot)
    q = robot.random_joint_positions(40, np.random.default_rng(2))
    # the numpy forward kinematics is Pinocchio's
    rotations, origins = Capsules.of(collision).joint_frames(q)
    data = robot.model.createData()
    for k, configuration in enumerate(robot.full_configuration(q)):
        pin.forwardKinematics(robot.model, data, configuration)
        for i in range(1, robot.model.njoints):
            assert np.abs(data.oMi[i].rotation - rotations[k, i]).max() < 1e-12
            assert np.abs(data.oMi[i].translation - origins[k, i]).max() < 1e-12
    exact = _mesh_distances(robot, collision, q[:12])
    capsules = Capsules.of(collision).pair_distances(q[:12])
    evaluator = ConvexBounds.of(collision).evaluator()
    pairs = np.arange(exact.shape[1])
    hulls = np.array([evaluator.hulls(c, pairs) for c in robot.full_configuration(q[:12])])
    pieces = np.array([evaluator.pieces(c, pairs) for c in robot.full_configuration(q[:12])])
    assert np.all(capsules <= exact + 1e-9) and np.all(hulls <= exact + 1e-9) and np.all(pieces <= exact + 1e-9)
    assert np.all(pieces >= hulls - 1e-4)  # pieces are tighter than the hulls (to GJK's tolerance)
    assert np.median(exact - capsules) < 0.1  # and the capsules are no empty bound


@pytest.mark.parametrize("name", ["ur10", "panda"])
def test_the_levers_bound_how_fast_pair_distances_change(checkers, name):
    robot, path = checkers(name)
    rng = np.random.default_rng(3)
    q = robot.random_joint_positions(30, rng, 0.1)
    speeds = rng.uniform(-2.0, 2.0, q.shape)
    step = 1e-4
    rates = np.abs(_mesh_distances(robot, path.collision, q + step * speeds) - _mesh_distances(robot, path.collision, q)) / step
    bound = np.abs(speeds) @ path.levers.T  # (N, P)
    assert np.all(rates <= bound * (1 + 1e-3) + 1e-6), np.max(rates - bound)
    assert np.max(rates / np.maximum(bound, 1e-12)) > 0.2  # a bound that means something


def test_the_path_check_finds_a_collision_between_samples_and_passes_a_free_path(checkers):
    robot, path = checkers("ur10")
    elbow = robot.joint_names.index("elbow_joint")
    centre = np.zeros(robot.n_joints)
    centre[robot.joint_names.index("shoulder_lift_joint")] = -1.0

    def swing(times):  # the elbow folds the wrist into the upper arm around 0.31 s and 0.81 s only
        q = np.tile(centre, (len(times), 1))
        q[:, elbow] = 2.9 * np.sin(2 * np.pi * (times - 0.0625))
        return q

    samples = swing(np.arange(8) / 8)
    assert path.collision.is_free(samples).all()  # no sample of 8 falls there
    assert not path.collision.is_free(swing(np.array([0.3125]))).any()
    speeds = np.zeros(robot.n_joints)
    speeds[elbow] = 2.9 * 2 * np.pi
    hit = path.first_collision(swing, 1.0, 8, speeds)
    assert hit is not None and 0.0 < hit[0] < 0.375, hit  # (the start of the interval it cannot prove)

    def nod(times):  # a small motion far from every other link
        q = np.tile(centre, (len(times), 1))
        q[:, elbow] = 0.3 * np.sin(2 * np.pi * times)
        return q

    speeds[elbow] = 0.3 * 2 * np.pi
    assert path.first_collision(nod, 1.0, 8, speeds) is None
    dense = _mesh_distances(robot, path.collision, nod(np.linspace(0, 1, 100)))
    assert dense.min() >= path.clearance


# ----------------------------------------------------------------------------- planned trajectories


@pytest.mark.parametrize("name", ["ur10", "panda"])
def test_planned_trajectories_keep_every_limit_at_every_sample(planned, name):
    limits, plan = planned(name)
    robot, trajectory = limits.robot, plan.trajectory
    times = np.arange(2001) / 100.0  # the written samples
    q, qd, qdd = trajectory.at(times)
    assert np.all(q >= limits.joints.lower - 1e-12) and np.all(q <= limits.joints.upper + 1e-12)
    assert np.all(np.abs(qd) <= limits.joints.velocity + 1e-12)
    assert np.all(np.abs(qdd) <= limits.joints.acceleration + 1e-12)
    assert np.all(np.abs(limits.torques(q, qd, qdd)) <= limits.effort)
    # at rest at both ends, and periodic
    assert np.abs(qd[[0, -1]]).max() < 1e-9 and np.abs(qdd[[0, -1]]).max() < 1e-9
    assert np.abs(q[0] - q[-1]).max() < 1e-9
    # free of self-collision at every written sample and at four times as many instants between them, with the
    # clearance kept
    dense = np.arange(8000) / 400.0
    assert limits.collision.collision.is_free(trajectory.at(dense)[0]).all()
    assert _mesh_distances(robot, limits.collision.collision, q[::20]).min() >= limits.collision.clearance
    # no worse than the best random feasible trajectory it started from
    best = min(f.condition_number for f in plan.baseline.figures)
    assert plan.figures.condition_number <= best * (1 + 1e-9)
    # its figure is the condition number of the base regressor on the written samples of a period (the second
    # repeats the first)
    assert plan.figures.condition_number == pytest.approx(
        pincal.dynamics.base_regressor_condition(plan_regressor(robot), _motion(trajectory, times[:1000]),
                                                 _base(robot)), rel=1e-9)


def plan_regressor(robot):
    return pincal.dynamics.TorqueRegressor(robot)


def _base(robot):
    return pincal.dynamics.structural_base_parameters(plan_regressor(robot))


def _motion(trajectory, times):
    from pincal.dynamics.signals import Motion

    q, qd, qdd = trajectory.at(times)
    return Motion(times, q, qd, qdd, np.zeros(q.shape))


@pytest.mark.parametrize("name", list(ARMS))
def test_identification_on_a_planned_trajectory_recovers_the_truth(planned, name):
    limits, plan = planned(name)
    robot = limits.robot
    rng = np.random.default_rng(21)
    truth = perturbed_dynamics(robot, rng)
    held = simulate_torques(truth, fourier_trajectory(robot, 15.0, rng), 100.0, NOISE, rng, jitter=0.2)
    z_all = []
    for draw in range(3):  # one draw's errors are correlated across parameters: three noise draws of one truth
        training = simulate_torques(truth, plan.trajectory, 100.0, NOISE, np.random.default_rng(100 + draw))
        result = pincal.identify_dynamics(robot, training, held_out=held)
        # the identified base parameters (least squares, then physically consistent) against the truth's, in
        # least squares' covariance: per parameter, and along every direction (the Mahalanobis length per
        # parameter, 1 for a covariance that holds; a biased fit, or one whose covariance is too small in some
        # direction, is far above it)
        ls = result.least_squares
        for values in (ls.values, ls.base.values(result.theta)):
            error = values - ls.base.values(truth.theta)
            z_all.append(error / ls.std)
            assert error @ np.linalg.solve(ls.covariance, error) / len(error) < 2.5, (draw, np.sort(np.abs(z_all[-1])))
        assert result.consistent_bodies.all()
        for score in result.validation.joints:  # held out on another trajectory: at the noise
            assert 0.9 * NOISE < score.rms["identified"] < 1.1 * NOISE, (score.joint, score.rms)
    z = np.concatenate(z_all)
    assert np.mean(np.abs(z) <= 3.0) >= 0.95 and np.sqrt(np.mean(z**2)) < 1.5, np.sort(np.abs(z))[-8:]


# ----------------------------------------------------------------------------- the commands


def test_the_plan_command_writes_a_trajectory_that_simulate_and_the_reader_take(tmp_path, capsys):
    out, report = tmp_path / "traj.csv", tmp_path / "plan.json"
    assert main(["plan", "kinova", "--trajectory", "--duration", "10", "--harmonics", "4", "--rate", "50",
                 "--out", str(out), "--report", str(report), "--time-limit", "6", "--random", "3",
                 "--floor", "-0.5"]) == 0
    printed = capsys.readouterr().out
    assert "base regressor condition number" in printed and "planned / median" in printed
    document = json.loads(report.read_text())
    robot = pincal.load_robot("kinova")
    recording = read_recording(out, robot, require_torques=False)
    assert recording.n_samples == 501 and np.isnan(recording.torques).all()
    header = out.read_text().splitlines()[0].split(",")
    assert header[-robot.n_joints:] == [f"{j}.effort" for j in robot.joint_names]
    # the report's coefficients are the trajectory written
    times = recording.times
    w = 2 * np.pi / document["trajectory"]["period"]
    for k, coefficients in enumerate(document["trajectory"]["coefficients"]):
        orders = np.arange(1, len(coefficients["sine"]) + 1)
        q = coefficients["centre"] + np.sin(w * np.outer(times, orders)) @ (np.array(coefficients["sine"]) / (w * orders)) \
            - np.cos(w * np.outer(times, orders)) @ (np.array(coefficients["cosine"]) / (w * orders))
        assert np.abs(q - recording.positions[:, k]).max() < 1e-12
    assert 1 <= document["random"]["count"] <= 3 and document["search"]["seconds"] < 6.0
    assert document["collision_check"]["clearance"] == 0.005
    # simulate takes it, and its bag reads back to the same samples
    assert main(["simulate", "kinova", "--dynamics", "--trajectory", str(out), "--out", str(tmp_path / "rec.csv"),
                 "--bag", str(tmp_path / "rec_bag")]) == 0
    from pincal.dynamics.recording_bag import read_bag_recording
    from pincal.dynamics.transmission import Transmission

    simulated = read_recording(tmp_path / "rec.csv", robot)
    bag = read_bag_recording(tmp_path / "rec_bag", Transmission.direct(robot.joint_names))
    assert np.abs(simulated.positions - recording.positions).max() < 1e-12
    assert np.array_equal(bag.positions, simulated.positions) and np.array_equal(bag.torques, simulated.torques)


def test_a_trajectory_file_is_a_recording_without_torques(tmp_path, robots):
    robot = robots("ur10", "tool0")
    trajectory = fourier_trajectory(robot, 10.0, np.random.default_rng(0))
    from pincal.dynamics.trajectory import trajectory_csv

    path = tmp_path / "traj.csv"
    path.write_bytes(trajectory_csv(trajectory, 50.0))
    recording = read_recording(path, robot, require_torques=False)
    assert np.abs(recording.positions - trajectory.at(recording.times)[0]).max() == 0.0
    assert np.abs(sampled_trajectory(recording).at(recording.times)[0] - recording.positions).max() < 1e-12
    with pytest.raises(pincal.errors.DataError, match="every torque cell is empty"):
        read_recording(path, robot)
    lines = path.read_text().splitlines()
    lines[3] = lines[3] + "1.5"  # one effort cell filled (the row's last): the others are empty
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(pincal.errors.DataError, match="line 2, column 'wrist_3_joint.effort': empty cell"):
        read_recording(path, robot)


def test_fitted_trajectories_keep_their_limits_between_samples(robots):
    robot = robots("panda", "panda_link8")
    limits = joint_limits(robot, 0.1, 1.0, 2.0)
    for seed in range(5):
        trajectory = fourier_trajectory(robot, 6.0, np.random.default_rng(seed), harmonics=6, period=3.0,
                                        limits=limits)
        q, qd, qdd = trajectory.at(np.linspace(0.0, 3.0, 200_001))
        assert np.all(q >= limits.lower - 1e-12) and np.all(q <= limits.upper + 1e-12)
        assert np.abs(qd).max() <= 1.0 + 1e-12 and np.abs(qdd).max() <= 2.0 + 1e-12
        assert np.abs(qd).max() > 0.5 or np.abs(qdd).max() > 1.0  # scaled up to a limit, not far inside


def test_identify_dynamics_lists_the_structural_base_parameters(capsys):
    assert main(["identify", "ur10", "--dynamics"]) == 0
    document = json.loads(capsys.readouterr().out)
    robot = pincal.load_robot("ur10")
    regressor = pincal.dynamics.TorqueRegressor(robot)
    base = pincal.dynamics.structural_base_parameters(regressor)
    assert document["kind"] == "pincal-dynamics-structure" and document["tool_frame"] == "tool0"
    assert document["structural_base_parameters"] == base.n_base == len(document["base_parameters"]) == 58
    assert document["parameters"] == regressor.n_parameters
    named = {row["name"] for row in document["base_parameters"]} | {row["name"] for row in document["not_identifiable"]}
    assert named == set(regressor.names)
    for row in document["base_parameters"]:
        assert row["combination"].startswith(row["name"])
    # the first link's mass on a vertical axis moves no torque; the last's first moment folds into others
    reasons = {row["name"]: row for row in document["not_identifiable"]}
    assert reasons["shoulder_link.m"]["reason"] == "no effect"
    assert any(row["reason"] == "combination" and row["merged_into"] for row in document["not_identifiable"])


# ----------------------------------------------------------------------------- refusals (subprocesses)


@pytest.mark.parametrize("args, expected", [
    (["--duration", "0.5"], ["--duration 0.5 s", "too short for 5 harmonics", "--rate 100 Hz"]),
    (["--duration", "20", "--period", "6"], ["not a whole number of --period 6 s periods", "18 or 24 s"]),
    (["--duration", "5", "--period", "10"], ["shorter than one --period"]),
    (["--duration", "20", "--floor", "3"], ["no trajectory meets the floor limit", "below the --floor"]),
    (["--duration", "20", "--payload", "300,0,0,0.1"], ["no trajectory meets the torque limit", "effort limit"]),
    (["--duration", "20", "--max-velocity", "1e-5", "--time-limit", "10"],
     ["no trajectory within the limits identifies the 58 base parameters"]),
    (["--duration", "20", "--max-velocity", "wrist_9_joint=1"], ["--max-velocity takes", "shoulder_pan_joint"]),
    (["--duration", "20", "--harmonics", "1"], ["--harmonics must be"]),
    (["--duration", "20", "--n", "10"], ["--n is for a plan of configurations"]),
    (["--duration", "20", "--criterion", "O2"], ["--criterion O2 is for configurations"]),
    ([], ["--trajectory needs --duration"]),
])
def test_infeasible_or_malformed_trajectory_requests_are_refused(tmp_path, args, expected):
    from hostile import assert_refused, listing, pincal as run

    before = listing(tmp_path)
    result = run("plan", "ur10", "--trajectory", "--out", "traj.csv", "--report", "plan.json", *args, cwd=tmp_path)
    assert_refused(result, tmp_path, before, {}, *expected)


def test_trajectory_options_without_trajectory_and_dynamics_with_kinematic_options_are_refused(tmp_path):
    from hostile import assert_refused, listing, pincal as run

    before = listing(tmp_path)
    assert_refused(run("plan", "ur10", "--n", "10", "--duration", "20", "--out", "p.csv", cwd=tmp_path), tmp_path,
                   before, {}, "--duration is for --trajectory")
    assert_refused(run("plan", "ur10", "--n", "10", "--criterion", "cond", "--out", "p.csv", cwd=tmp_path), tmp_path,
                   before, {}, "--criterion cond is for --trajectory")
    assert_refused(run("plan", "ur10", "--out", "p.csv", cwd=tmp_path), tmp_path, before, {}, "--n is required")
    assert_refused(run("identify", "ur10", "--dynamics", "--measure", "pose", cwd=tmp_path), tmp_path, before, {},
                   "--measure is for kinematic identification")
