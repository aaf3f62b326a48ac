"""Calibration tables (plane contacts), ball bars (distances) and the scale they can or cannot fix."""

import numpy as np
import pytest
from jacobian_check import jacobian_mismatch

from pincal.campaigns.simulate import perturbed_truth, simulate_campaign, simulate_plane_contacts, table_planes
from pincal.fit.calibration import calibrate
from pincal.fit.identifiability import scale_is_observable
from pincal.measurements import DistanceMeasurements, PlaneContacts
from pincal.model.parametrisation import parametrise
from pincal.model.scale import scale_direction
from pincal.transforms import kabsch


@pytest.fixture(scope="module")
def table(robots):
    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(1)
    truth = perturbed_truth(robot, rng)
    planes = table_planes(truth, rng)
    contacts = simulate_plane_contacts(truth, planes, 25, 10e-6, rng)
    holes = simulate_campaign(truth, 6, 10e-6, rng)
    return robot, truth, planes, contacts, holes


def _held_out(robot, truth, result, align=False):
    new = robot.random_joint_positions(300, np.random.default_rng(0), 0.05)
    predicted, measured = result.predict(new)[:, 0], truth.measure(new)[:, 0]
    if align:
        t = kabsch(predicted, measured)
        predicted = predicted @ t.rotation.T + t.translation
    return np.sqrt(np.mean(np.sum((predicted - measured) ** 2, axis=1)))


def test_jacobians_match_finite_differences(robots):
    import pinocchio as pin

    robot = robots("panda", "panda_link8")
    rng = np.random.default_rng(2)
    q = robot.random_joint_positions(8, rng)
    models = [
        PlaneContacts(q, ("A", "B", "A", "C", "B", "C", "A", "B"), 1.0),
        DistanceMeasurements(q, robot.random_joint_positions(8, rng), rng.uniform(0.2, 0.8, 8), 1.0),
    ]
    param = parametrise(robot, 1, "points", ("A", "B", "C"))
    param = param.with_plane_frames([pin.exp3(rng.normal(size=3)) for _ in range(3)])
    phi = param.with_base_and_tool(param.nominal + rng.normal(0, 1e-2, param.size), pin.SE3.Random(), rng.normal(0, .1, (1, 3)))
    for model in models:
        bad = jacobian_mismatch(model, param, phi)
        assert not bad, (type(model).__name__, bad)


def test_table_with_reference_holes_recovers_the_arm(table):
    """Three unknown planes touched 25 times each, plus six known points: better than 0.1 mm."""
    robot, truth, _, contacts, holes = table
    result = calibrate(robot, [contacts, holes], prior=None)
    assert result.converged and result.scale_observable
    assert _held_out(robot, truth, result) < 0.1e-3
    assert 0.5 < result.noise < 1.5


def test_planes_alone_cannot_tell_the_scale(table):
    robot, truth, _, contacts, _ = table
    result = calibrate(robot, contacts, prior=None)
    assert not result.scale_observable
    # The lengths keep the nominal scale: no collapse, no invented scale.
    lengths = result.param.length_mask()
    assert np.linalg.norm(result.phi[lengths]) == pytest.approx(np.linalg.norm(result.param.nominal[lengths]))
    assert result.rms_after < 30e-6  # the contacts are explained
    unidentified = {u.name for u in result.identifiability.unidentifiable}
    assert {f"base.{k}" for k in ("x", "y", "z", "rx", "ry", "rz")} <= unidentified  # planes take the frame
    assert _held_out(robot, truth, result, align=True) < 2e-3


def test_scale_observability_criterion(table):
    robot, truth, _, contacts, holes = table
    param = parametrise(robot, 1, "points", contacts.plane_names)
    from pincal.fit.registration import initial_parameters

    param, phi = initial_parameters(param, [contacts, holes])
    for models, expected in [([contacts], False), ([contacts, holes], True), ([holes], True)]:
        parts = [m.linearize(param, phi) for m in models]
        residual = np.concatenate([p[0] for p in parts])
        jacobian = np.vstack([p[1] for p in parts])
        assert scale_is_observable(jacobian, residual, scale_direction(param, phi)) is expected


def test_prismatic_travel_fixes_the_scale(robots):
    robot = robots("tiago", "arm_tool_link")
    rng = np.random.default_rng(3)
    truth = perturbed_truth(robot, rng)
    contacts = simulate_plane_contacts(truth, table_planes(truth, rng), 20, 10e-6, rng)
    result = calibrate(robot, contacts, prior=None)
    assert result.scale_observable


def test_distances_fix_the_scale_not_the_frame(robots):
    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(4)
    truth = perturbed_truth(robot, rng)
    a, b = robot.random_joint_positions(80, rng, 0.05), robot.random_joint_positions(80, rng, 0.05)
    lengths = np.linalg.norm(truth.measure(a)[:, 0] - truth.measure(b)[:, 0], axis=1) + rng.normal(0, 5e-6, 80)
    result = calibrate(robot, DistanceMeasurements(a, b, lengths, 5e-6), prior=None)
    assert result.converged and result.scale_observable
    unidentified = {u.name for u in result.identifiability.unidentifiable}
    assert {f"base.{k}" for k in ("x", "y", "z", "rx", "ry", "rz")} <= unidentified
    assert _held_out(robot, truth, result, align=True) < 50e-6


def test_plane_csv_through_the_cli(table, tmp_path, capsys):
    import json

    from pincal.cli import main
    from pincal.io.measurements_csv import write_measurements

    robot, _, _, contacts, holes = table
    joints = np.vstack([contacts.joint_positions, holes.joint_positions])
    points = np.vstack([np.full((contacts.n_rows, 1, 3), np.nan), holes.points])
    planes = list(contacts.planes) + [""] * holes.n_rows
    write_measurements(tmp_path / "table.csv", robot.joint_names, joints, points, extra_columns={"plane": planes})
    code = main(["calibrate", "ur10", "--data", str(tmp_path / "table.csv"), "--tool", "tool0", "--noise", "1e-5",
                 "--prior", "none", "--out", str(tmp_path / "c.urdf"), "--report", str(tmp_path / "r.json")])
    assert code == 0
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["scale_identifiable"] is True
    assert [p["name"] for p in report["planes"]] == ["A", "B", "C"]
    assert "3 planes" in capsys.readouterr().out
