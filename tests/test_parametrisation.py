"""Tests for pincal.model.parametrisation: exact nominal kinematics, names, retraction."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from conftest import ARM_IDS, ARMS, full_configuration, random_se3
from pincal.model.parametrisation import parametrise

N_CONFIGURATIONS = 1000


def _placement_errors(a: pin.SE3, b: pin.SE3) -> tuple[float, float]:
    """Translation [m] and rotation [rad] distance of two placements."""
    translation = float(np.linalg.norm(a.translation - b.translation))
    rotation = float(np.linalg.norm(pin.log3(a.rotation.T @ b.rotation)))
    return translation, rotation


@pytest.mark.parametrize("name, tool", ARMS, ids=ARM_IDS)
def test_nominal_reproduces_full_model(robots, name, tool):
    """param.model(nominal) == the full URDF model, tool frame and every chain joint frame."""
    _check_nominal_reproduces_full_model(robots(name, tool))


def test_nominal_reproduces_full_model_prismatic_arm(prismatic_arm):
    """The same on an arm with prismatic joints inside the chain and an off-chain branch."""
    _check_nominal_reproduces_full_model(prismatic_arm)


def _check_nominal_reproduces_full_model(robot):
    name, tool = robot.source, robot.tool_frame
    param = parametrise(robot)
    rng = np.random.default_rng(1234)
    readings = robot.random_joint_positions(N_CONFIGURATIONS, rng)

    chain_model = param.model(param.nominal)
    chain_data = chain_model.createData()
    full_model = robot.model
    full_data = full_model.createData()
    tool_full = full_model.getFrameId(tool)
    tool_chain = chain_model.getFrameId(tool)
    assert tool_chain == robot.tool_frame_id
    joints_full = [full_model.getJointId(j.name) for j in robot.chain]
    assert all(j < full_model.njoints for j in joints_full)

    q_chain = robot.configuration(readings)
    q_full = full_configuration(robot, readings)
    worst_t, worst_r = 0.0, 0.0
    for qc, qf in zip(q_chain, q_full):
        pin.framesForwardKinematics(chain_model, chain_data, qc)
        pin.framesForwardKinematics(full_model, full_data, qf)
        pairs = [(chain_data.oMf[tool_chain], full_data.oMf[tool_full])]
        pairs += [(chain_data.oMi[j.index], full_data.oMi[jf]) for j, jf in zip(robot.chain, joints_full)]
        for a, b in pairs:
            t, r = _placement_errors(a, b)
            worst_t, worst_r = max(worst_t, t), max(worst_r, r)
    assert worst_t < 1e-12, f"{name}: translation error {worst_t:.3g} m"
    assert worst_r < 1e-12, f"{name}: rotation error {worst_r:.3g} rad"


@pytest.mark.parametrize("fold_offsets", [True, False])
@pytest.mark.parametrize("name, tool", ARMS, ids=ARM_IDS)
def test_all_joints_at_once_match_each_joint_link(robots, name, tool, fold_offsets):
    """The batched placements equal each JointLink's composition of elementary rotations, off nominal."""
    _check_batched_placements(parametrise(robots(name, tool)), fold_offsets)


def test_all_joints_at_once_match_each_joint_link_prismatic_arm(prismatic_arm):
    """The same with prismatic joints (a slide, and theta as a parameter after it)."""
    param = parametrise(prismatic_arm)
    assert any(link.joint.prismatic for link in param.links) and any("theta" in link.kinds for link in param.links)
    _check_batched_placements(param, True)
    _check_batched_placements(param, False)


def _check_batched_placements(param, fold_offsets: bool) -> None:
    rng = np.random.default_rng(7)
    for _ in range(5):
        phi = param.nominal + 0.1 * rng.standard_normal(param.size)
        batched = param.joint_placements(phi, fold_offsets)
        for link, block, got in zip(param.links, param.joint_slices, batched):
            values = phi[block].copy()
            if not fold_offsets:
                values[-1] = 0.0
            expected = link.placement(values)
            assert np.abs(got.homogeneous - expected.homogeneous).max() < 1e-12, f"{link.joint.name} ({link.form})"


@pytest.mark.parametrize("name, tool", ARMS, ids=ARM_IDS)
def test_the_test_sees_a_wrong_model(robots, name, tool):
    """Sanity check of the comparison above: a 1e-9 rad encoder offset is detected."""
    robot = robots(name, tool)
    param = parametrise(robot)
    phi = param.nominal.copy()
    phi[param.index(f"{robot.chain[-2].name}.offset")] = 1e-9
    model, data = param.model(phi), None
    data = model.createData()
    full_data = robot.model.createData()
    readings = robot.random_joint_positions(5, np.random.default_rng(0))
    for qc, qf in zip(robot.configuration(readings), full_configuration(robot, readings)):
        pin.framesForwardKinematics(model, data, qc)
        pin.framesForwardKinematics(robot.model, full_data, qf)
        _, r = _placement_errors(data.oMf[robot.tool_frame_id], full_data.oMf[robot.model.getFrameId(tool)])
        assert r > 5e-10


@pytest.mark.parametrize("name, tool", ARMS, ids=ARM_IDS)
def test_nominal_parameters_are_not_absurd(robots, name, tool):
    robot = robots(name, tool)
    param = parametrise(robot)
    assert param.nominal.shape == (param.size,)
    assert np.all(np.isfinite(param.nominal))
    for p, value in zip(param.parameters, param.nominal):
        if p.kind in ("d", "a"):
            assert abs(value) < 2.0, f"{p.name} = {value}"
        if p.kind in ("alpha", "beta", "theta"):
            assert abs(value) <= np.pi + 1e-12, f"{p.name} = {value}"
        if p.kind == "offset":
            assert value == 0.0
    # Base and tool blocks start at zero.
    assert np.all(param.nominal[param.base_slice] == 0.0)
    assert np.all(param.nominal[param.tool_slice] == 0.0)


def test_ur10_parallel_axes_use_hayati(robots):
    robot = robots("ur10", "tool0")
    param = parametrise(robot)
    forms = {link.joint.name: link.form for link in param.links}
    assert forms == {
        "shoulder_pan_joint": "root",
        "shoulder_lift_joint": "dh",
        "elbow_joint": "hayati",
        "wrist_1_joint": "hayati",
        "wrist_2_joint": "dh",
        "wrist_3_joint": "dh",
    }
    for joint in ("elbow_joint", "wrist_1_joint"):
        assert f"{joint}.beta" in param.names
        assert f"{joint}.d" not in param.names
    # The long UR10 links are the Hayati "a" lengths, not exploding DH "d".
    assert abs(param.nominal[param.index("elbow_joint.a")]) == pytest.approx(0.612, abs=1e-9)
    assert abs(param.nominal[param.index("wrist_1_joint.a")]) == pytest.approx(0.5723, abs=1e-9)


@pytest.mark.parametrize("n_markers", [1, 3])
@pytest.mark.parametrize("name, tool", ARMS, ids=ARM_IDS)
def test_parameter_names(robots, name, tool, n_markers):
    robot = robots(name, tool)
    param = parametrise(robot, n_markers)
    names = param.names
    assert len(set(names)) == len(names) == param.size

    expected = []
    for joint, link, block in zip(robot.chain, param.links, param.joint_slices):
        assert link.joint.name == joint.name
        kinds = tuple(param.parameters[i].kind for i in range(block.start, block.stop))
        assert kinds == link.kinds
        assert kinds[-1] == "offset"
        expected += [f"{joint.name}.{kind}" for kind in kinds]
    expected += [f"base.{k}" for k in ("x", "y", "z", "rx", "ry", "rz")]
    expected += [f"marker{m}.{k}" for m in range(1, n_markers + 1) for k in "xyz"]
    assert names == tuple(expected)

    for p in param.parameters:
        if p.block == "joint":
            assert p.name == f"{p.joint}.{p.kind}"
            assert p.unit == ("m" if p.kind in ("d", "a") or (p.kind == "offset" and _prismatic(robot, p.joint)) else "rad")
        else:
            assert p.joint is None

    assert [link.form for link in param.links][0] == "root"
    assert param.links[0].kinds == ("offset",)
    for k, link in enumerate(param.links[1:], start=1):
        theta = ("theta",) if robot.chain[k - 1].prismatic else ()
        geometric = ("d", "a", "alpha") if link.form == "dh" else ("a", "alpha", "beta")
        assert link.kinds == (*theta, *geometric, "offset")

    for i, n in enumerate(names):
        assert param.index(n) == i


def _prismatic(robot, joint_name: str) -> bool:
    return next(j for j in robot.chain if j.name == joint_name).prismatic


def test_index_is_exact(robots):
    param = parametrise(robots("xarm7", "link7"))
    assert param.index("joint1.offset") != param.index("joint7.offset")
    assert param.names[param.index("joint1.offset")] == "joint1.offset"
    assert param.names[param.index("joint7.offset")] == "joint7.offset"
    for unknown in ("joint1", "joint", "joint1.", "oint1.offset", "joint1.offse", "joint10.offset",
                    "JOINT1.offset", " joint1.offset", "base", "marker2.x", "marker1"):
        with pytest.raises(KeyError):
            param.index(unknown)


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("name, tool", [ARMS[0], ARMS[5]], ids=[ARM_IDS[0], ARM_IDS[5]])
def test_retract_base_is_right_exp6(robots, name, tool, seed):
    robot = robots(name, tool)
    param = parametrise(robot, n_markers=2)
    rng = np.random.default_rng(seed)
    base = random_se3(rng)
    phi = param.with_base_and_tool(param.nominal + rng.normal(0.0, 1e-2, param.size), base, rng.normal(0, 0.1, (2, 3)))
    assert np.allclose(param.base_placement(phi).homogeneous, base.homogeneous, atol=1e-12)

    delta = rng.normal(0.0, 0.3, param.size)
    out = param.retract(phi, delta)
    expected = base * pin.exp6(pin.Motion(delta[param.base_slice]))
    got = param.base_placement(out)
    assert np.allclose(got.homogeneous, expected.homogeneous, atol=1e-10)
    # Not the left (world) perturbation, nor the additive update.
    left = pin.exp6(pin.Motion(delta[param.base_slice])) * base
    assert not np.allclose(got.homogeneous, left.homogeneous, atol=1e-3)
    # Joint and tool blocks are additive.
    for block in (*param.joint_slices, param.tool_slice):
        np.testing.assert_allclose(out[block], phi[block] + delta[block], rtol=0, atol=1e-15)
    np.testing.assert_allclose(param.tool_points(out), (phi[param.tool_slice] + delta[param.tool_slice]).reshape(2, 3))
    # The retraction with a zero step is the identity.
    assert np.allclose(param.base_placement(param.retract(phi, np.zeros(param.size))).homogeneous, base.homogeneous, atol=1e-12)
    # phi itself is not modified.
    assert np.allclose(param.base_placement(phi).homogeneous, base.homogeneous, atol=1e-12)
