"""The torque model: regressor against RNEA, bodies against Pinocchio, base parameters, equations, transmissions."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from conftest import ARMS
from pincal.dynamics.base_parameters import base_parameters
from pincal.dynamics.bodies import (
    consistency_margin,
    inertia_from_parameters,
    pseudo_inertia,
    pseudo_inertia_map,
    standard_parameters,
)
from pincal.dynamics.equations import Equations
from pincal.dynamics.regressor import TorqueRegressor, parameters_map
from pincal.dynamics.scales import parameter_scales
from pincal.dynamics.signals import Motion
from pincal.dynamics.transmission import parse_transmission

DYNAMIC_ARMS = [a for a in ARMS if a[0] != "fanuc_r2000ic_165f"]  # (its URDF has no inertials)


def random_body(rng) -> pin.Inertia:
    """A physically consistent inertia: four point masses [kg] within 0.3 m."""
    total = pin.Inertia.Zero()
    for _ in range(4):
        c = rng.uniform(-0.3, 0.3, 3)
        m = rng.uniform(0.1, 2.0)
        total += pin.Inertia(m, c, np.zeros((3, 3)))
    return total


def random_motion(robot, rng, n=40) -> Motion:
    q = robot.random_joint_positions(n, rng)
    qd, qdd = rng.normal(size=q.shape), rng.normal(size=q.shape)
    return Motion(np.zeros(n), q, qd, qdd, rng.normal(size=q.shape))


@pytest.mark.parametrize("name,tool", DYNAMIC_ARMS, ids=[a[0] for a in DYNAMIC_ARMS])
def test_regressor_reproduces_rnea_and_bodies_add_up(robots, name, tool):
    robot = robots(name, tool)
    regressor = TorqueRegressor(robot)
    rng = np.random.default_rng(3)
    motion = random_motion(robot, rng)
    nominal = regressor.nominal()
    predicted = regressor.predict(nominal, motion)
    model, data = robot.chain_model, robot.chain_model.createData()
    expected = np.array([pin.rnea(model, data, c, v, a)
                         for c, v, a in zip(robot.configuration(motion.q), motion.qd, motion.qdd)])
    assert np.abs(predicted - expected).max() < 1e-10 * max(1.0, np.abs(expected).max())
    for body in regressor.bodies:  # the URDF links of each body add up to Pinocchio's body
        total = pin.Inertia.Zero()
        for link in body.links:
            total += link.placement.act(link.inertia)
        assert np.allclose(total.toDynamicParameters(), body.nominal.toDynamicParameters(), atol=1e-12)
        assert body.carrier in [link.name for link in body.links]


def test_regressor_on_prismatic_and_continuous_joints(prismatic_arm):
    regressor = TorqueRegressor(prismatic_arm)
    rng = np.random.default_rng(1)
    theta = regressor.nominal()
    for b, body in enumerate(regressor.bodies):  # give every body a physical random inertia
        theta[10 * b: 10 * b + 10] = standard_parameters(pin.Inertia.Random())
    motion = random_motion(prismatic_arm, rng, 20)
    model = pin.Model(prismatic_arm.chain_model)
    for b in range(len(regressor.bodies)):
        model.inertias[b + 1] = inertia_from_parameters(theta[10 * b: 10 * b + 10])
    data = model.createData()
    expected = np.array([pin.rnea(model, data, c, v, a)
                         for c, v, a in zip(prismatic_arm.configuration(motion.q), motion.qd, motion.qdd)])
    friction = regressor.indices("viscous")
    theta[friction] = 0.3
    expected += 0.3 * motion.qd
    assert np.abs(regressor.predict(theta, motion) - expected).max() < 1e-10


def test_coupled_transmission_puts_a_motor_on_both_joints(robots):
    robot = robots("ur10", "tool0")
    names = robot.joint_names
    transmission = parse_transmission(names, "wrist_2_joint=45,wrist_3_joint=32", ["wrist_3_joint:wrist_2_joint=32"])
    regressor = TorqueRegressor(robot, transmission)
    rng = np.random.default_rng(0)
    motion = random_motion(robot, rng, 5)
    theta = np.zeros(regressor.n_parameters)
    k = regressor.names.index("wrist_3_joint.viscous")
    theta[k] = 0.01  # motor side
    torques = regressor.predict(theta, motion)
    motor_velocity = 32 * motion.qd[:, 4] + 32 * motion.qd[:, 5]
    # tau = G^T tau_m: the motor of wrist 3 acts on wrist 2 and wrist 3, with ratio 32 on both
    assert np.allclose(torques[:, 5], 32 * 0.01 * motor_velocity, rtol=1e-12)
    assert np.allclose(torques[:, 4], 32 * 0.01 * motor_velocity, rtol=1e-12)
    assert np.allclose(torques[:, :4], 0.0)
    signal = rng.normal(size=(3, 6))
    gains = np.ones(6)
    converted = parse_transmission(names, "wrist_2_joint=45,wrist_3_joint=32", ["wrist_3_joint:wrist_2_joint=32"],
                                   ",".join(f"{n}=1" for n in names)).joint_torques(signal)
    assert np.allclose(converted[:, 4], 45 * signal[:, 4] + 32 * signal[:, 5])  # tau5 = 45 s5 + 32 s6
    assert np.allclose(converted[:, 5], 32 * signal[:, 5]) and gains.all()


def test_parameters_map_moves_inertias_as_pinocchio_does():
    rng = np.random.default_rng(2)
    for _ in range(20):
        inertia = pin.Inertia.Random()
        placement = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))
        moved = parameters_map(placement) @ standard_parameters(inertia)
        assert np.allclose(moved, standard_parameters(placement.act(inertia)), atol=1e-12)


def test_pseudo_inertia_decides_physical_consistency():
    mapping = pseudo_inertia_map()
    rng = np.random.default_rng(4)
    for _ in range(30):
        parameters = standard_parameters(random_body(rng))
        assert np.allclose(mapping @ parameters, pseudo_inertia(parameters).reshape(16))
        assert consistency_margin(parameters) >= -1e-12
    # a body whose principal moments break the triangle inequality (1 + 1 < 3) has no realising density
    broken = standard_parameters(pin.Inertia(1.0, np.zeros(3), np.diag([1.0, 1.0, 3.0])))
    assert consistency_margin(broken) < 0
    assert consistency_margin(standard_parameters(pin.Inertia(1.0, np.zeros(3), np.diag([1.0, 2.0, 3.0])))) >= 0


@pytest.mark.parametrize("name,tool", [("ur10", "tool0"), ("panda", "panda_link8"), ("tiago", "arm_tool_link")])
def test_base_parameters_reproduce_the_torques_exactly(robots, name, tool):
    robot = robots(name, tool)
    regressor = TorqueRegressor(robot)
    rng = np.random.default_rng(5)
    motion = random_motion(robot, rng, 300)
    equations = Equations.build(regressor, motion, np.ones(robot.n_joints, bool))
    scales = parameter_scales(regressor)
    base = base_parameters(equations.design(np.ones(robot.n_joints)), scales, regressor.names, None)
    assert 0 < base.n_base < regressor.n_parameters
    theta = rng.normal(size=regressor.n_parameters) * scales
    check = random_motion(robot, np.random.default_rng(6), 30)
    full = regressor.matrix(check)
    # Y theta = Y_B (K theta): the dependent columns are exact combinations of the base ones
    assert np.allclose(full @ theta, full[:, :, base.base] @ base.values(theta), atol=1e-8 * np.abs(full @ theta).max())
    text = base.text(0)
    assert text.startswith(regressor.names[base.base[0]])
    # the base columns are independent: their scaled matrix has full column rank
    design = equations.design(np.ones(robot.n_joints))[:, base.base] * scales[base.base]
    assert np.linalg.matrix_rank(design) == base.n_base


def test_equations_keep_every_residual(robots):
    robot = robots("panda", "panda_link8")
    regressor = TorqueRegressor(robot)
    rng = np.random.default_rng(7)
    first, second = random_motion(robot, rng, 100), random_motion(robot, rng, 60)
    usable = np.ones(robot.n_joints, bool)
    usable[3] = False
    equations = Equations.build(regressor, first, usable).combined(Equations.build(regressor, second, usable))
    theta = rng.normal(size=regressor.n_parameters)
    rows = np.concatenate([regressor.matrix(first), regressor.matrix(second)])
    target = np.concatenate([first.torques, second.torques])
    direct = np.sum((rows @ theta - target) ** 2, axis=0)
    direct[3] = 0.0
    assert np.allclose(equations.residual_squares(theta), direct, rtol=1e-9)
    assert list(equations.counts) == [160, 160, 160, 0, 160, 160, 160]


def test_structural_base_parameters_and_a_trajectorys_condition_number(robots):
    from pincal.dynamics.structure import base_regressor_condition, structural_base_parameters
    from pincal.dynamics.trajectory import fourier_trajectory

    robot = robots("ur10", "tool0")
    regressor = TorqueRegressor(robot)
    base = structural_base_parameters(regressor)
    assert base.n_base == structural_base_parameters(regressor, seed=1).n_base  # the structure, not the draw
    assert not base.identified.size or base.identified.all()  # no noise: structure only
    times = np.linspace(0.0, 10.0, 500)
    slow = fourier_trajectory(robot, 10.0, np.random.default_rng(0), harmonics=2)
    rich = fourier_trajectory(robot, 10.0, np.random.default_rng(0), harmonics=6)
    conditions = [base_regressor_condition(regressor, Motion(times, *t.at(times), np.zeros((500, 6))), base)
                  for t in (slow, rich)]
    assert conditions[1] < conditions[0]  # six harmonics excite more than two
