"""Dynamic identification on simulated truths: recovery within the standard deviations, held-out torques at
the noise, physically consistent results, the URDF written back, payloads and drive gains."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from lxml import etree

import pincal
from pincal.dynamics.bodies import inertia_from_parameters, read_inertials
from pincal.dynamics.consistent import is_consistent
from pincal.dynamics.identification import Settings
from pincal.dynamics.recording import Payload
from pincal.dynamics.simulation import perturbed_dynamics, simulate_torques
from pincal.dynamics.trajectory import fourier_trajectory

NOISE = 0.2  # [N m]
THIRD_ARMS = [("ur10", "tool0"), ("panda", "panda_link8"), ("kinova", "j2s6s200_end_effector")]


def simulated(robots, name, tool, seed, duration=30.0, noise=NOISE, **trajectory):
    robot = robots(name, tool)
    rng = np.random.default_rng(seed)
    truth = perturbed_dynamics(robot, rng)
    training = simulate_torques(truth, fourier_trajectory(robot, duration, rng, **trajectory), 100.0, noise, rng)
    held = simulate_torques(truth, fourier_trajectory(robot, 15.0, rng), 100.0, noise, rng, jitter=0.2)
    return robot, truth, training, held


@pytest.fixture(scope="module", params=THIRD_ARMS, ids=[a[0] for a in THIRD_ARMS])
def identified(request, robots):
    name, tool = request.param
    robot, truth, training, held = simulated(robots, name, tool, seed=11)
    return truth, pincal.identify_dynamics(robot, training, held_out=held)


def test_held_out_torques_are_at_the_noise(identified):
    truth, result = identified
    for score in result.validation.joints:
        assert 0.9 * NOISE < score.rms["identified"] < 1.1 * NOISE, (score.joint, score.rms)
        assert score.rms["nominal"] > score.rms["identified"]
    assert not result.worse_than_nominal


def test_base_parameters_are_recovered_within_their_standard_deviations(identified):
    truth, result = identified
    ls = result.least_squares
    z = (ls.values - ls.base.values(truth.theta)) / ls.std
    assert np.mean(np.abs(z) <= 3.0) >= 0.97 and np.abs(z).max() < 4.5, np.sort(np.abs(z))[-5:]
    assert np.sqrt(np.mean(z**2)) < 1.4
    # the physically consistent fit's base parameters are as close (its prior only adds information)
    zc = (ls.base.values(result.theta) - ls.base.values(truth.theta)) / ls.std
    assert np.sqrt(np.mean(zc**2)) < 1.4 and result.consistent_bodies.all()


def test_the_written_urdf_reproduces_the_identified_torques(identified, tmp_path):
    truth, result = identified
    robot = result.robot
    path = tmp_path / "identified.urdf"
    result.write_urdf(path)
    reloaded = pincal.load_robot(path, robot.tool_frame)
    model = pin.Model(robot.chain_model)
    for b, body in enumerate(result.regressor.bodies):
        model.inertias[robot.chain[b].index] = inertia_from_parameters(result.theta[10 * b: 10 * b + 10])
    rng = np.random.default_rng(0)
    data, data2 = model.createData(), reloaded.chain_model.createData()
    for q in robot.configuration(robot.random_joint_positions(50, rng)):
        v, a = rng.normal(size=model.nv), rng.normal(size=model.nv)
        assert np.abs(pin.rnea(model, data, q, v, a) - pin.rnea(reloaded.chain_model, data2, q, v, a)).max() < 1e-9
    # every link written is physically consistent, and nothing but the carriers' inertials and the joints'
    # <dynamics> changed
    written = read_inertials(path.read_bytes(), str(path))
    carriers = {body.carrier for body in result.regressor.bodies}
    for name in carriers:
        moments = np.linalg.eigvalsh(np.asarray(written[name].inertia))
        assert written[name].mass > 0 and moments[0] >= 0 and moments[0] + moments[1] >= moments[2] - 1e-12
    assert _stripped(robot.urdf.data, carriers) == _stripped(path.read_bytes(), carriers)


def _stripped(data: bytes, carriers: set[str]) -> bytes:
    root = etree.fromstring(data)
    for link in root.iterchildren("link"):
        if link.get("name") in carriers and link.find("inertial") is not None:
            link.remove(link.find("inertial"))
    for joint in root.iterchildren("joint"):
        if joint.find("dynamics") is not None:
            joint.remove(joint.find("dynamics"))
    for comment in root.xpath("//comment()"):
        if "pincal" in (comment.text or ""):
            comment.getparent().remove(comment)
    return etree.tostring(root, method="c14n")


def test_the_consistent_fit_stays_consistent_where_least_squares_is_not(robots):
    # two seconds of a slow, small motion: the data hardly sees most parameters
    robot, truth, training, held = simulated(robots, "panda", "panda_link8", seed=3, duration=3.0, noise=1.0,
                                             margin=0.45, period=3.0, harmonics=2)
    result = pincal.identify_dynamics(robot, training, held_out=held, settings=Settings(prior_weight=1.0))
    assert not is_consistent(result.regressor, result.least_squares.theta).all()
    assert result.consistent_bodies.all()
    result.urdf_bytes()  # writable: every carrier link consistent
    assert result.consistent.status == "optimal"


def test_the_python_api(identified):
    truth, result = identified
    robot = result.robot
    rng = np.random.default_rng(1)
    q = robot.random_joint_positions(5, rng)
    qd, qdd = rng.normal(size=q.shape), rng.normal(size=q.shape)
    torques = result.predict(q, qd, qdd)
    assert torques.shape == (5, robot.n_joints)
    table = result.parameter_table()
    assert [row["name"] for row in table] == list(result.regressor.names)
    assert {"name", "unit", "value", "nominal", "std"} <= set(table[0])
    base = result.base_parameter_table()
    assert len(base) == result.least_squares.base.n_base and all(row["std"] > 0 for row in base)
    document = result.parameters_document()
    assert document["kind"] == "pincal-dynamics-parameters" and len(document["bodies"]) == robot.n_joints


def test_drive_gains_and_an_unknown_payload_are_identified(robots):
    robot = robots("panda", "panda_link8")
    rng = np.random.default_rng(5)
    truth = perturbed_dynamics(robot, rng)
    payload = Payload.point_mass(2.0, np.array([0.0, 0.05, 0.1]))
    free = simulate_torques(truth, fourier_trajectory(robot, 30.0, rng), 100.0, 0.05, rng)
    loaded = simulate_torques(truth, fourier_trajectory(robot, 30.0, rng), 100.0, 0.05, rng, payload=payload)
    scale = np.array([1.0, 0.87, 0.87, 0.87, 1.0, 1.0, 1.0])  # the drives report 13% low on joints 2-4
    free, loaded = (replace(r, torques=r.torques * scale) for r in (free, loaded))
    result = pincal.identify_dynamics(robot, [free, loaded], settings=Settings(identify_gains=True))
    gains = result.theta[result.regressor.indices("gain")]
    assert np.allclose(1.0 + gains, 1.0 / scale, atol=0.02), 1.0 + gains
    unknown = pincal.identify_dynamics(robot, [replace(free, torques=free.torques / scale),
                                               replace(loaded, torques=loaded.torques / scale,
                                                       payload=Payload(None))])
    mass = unknown.theta[unknown.regressor.indices("payload")][0]
    assert mass == pytest.approx(2.0, abs=0.1)
