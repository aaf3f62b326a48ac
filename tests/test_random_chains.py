"""Property tests on random serial chains: parallel, intersecting and coincident axes, prismatic joints.

Each chain is written as a URDF and loaded like any robot. The parametrisation
must reproduce its kinematics, its Jacobian must match finite differences,
and a simulated truth must be recovered exactly from noise-free data.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from jacobian_check import jacobian_mismatch
from pincal.fit.calibration import calibrate
from pincal.errors import IdentifiabilityError
from pincal.measurements import PositionMeasurements
from pincal.model.parametrisation import parametrise
from pincal.model.robot import load_robot
from pincal.campaigns.simulate import perturbed_truth, simulate_campaign

AXES = [(0, 0, 1), (0, 1, 0), (1, 0, 0), (0, 0, -1)]


@st.composite
def chains(draw):
    """(joint specs, tool origin): each joint (kind, axis, xyz, rpy, relation to the previous axis)."""
    n = draw(st.integers(2, 6))
    joints = []
    for k in range(n):
        kind = draw(st.sampled_from(["revolute", "revolute", "continuous", "prismatic"] if k else ["revolute", "prismatic"]))
        relation = draw(st.sampled_from(["free", "parallel", "coincident", "intersecting"]))
        if relation == "free":
            axis = tuple(draw(st.lists(st.floats(-1, 1), min_size=3, max_size=3)))
            if np.linalg.norm(axis) < 0.2:
                axis = (0.0, 0.0, 1.0)
            xyz = tuple(draw(st.lists(st.floats(-0.3, 0.3), min_size=3, max_size=3)))
            rpy = tuple(draw(st.lists(st.floats(-np.pi, np.pi), min_size=3, max_size=3)))
        else:
            axis = draw(st.sampled_from(AXES))
            offset = draw(st.floats(0.05, 0.4))
            xyz = {"parallel": (offset, 0.0, 0.0), "coincident": (0.0, 0.0, offset),
                   "intersecting": (0.0, 0.0, 0.0)}[relation]
            rpy = (0.0, 0.0, 0.0) if relation != "intersecting" else (np.pi / 2, 0.0, 0.0)
        joints.append((kind, axis, xyz, rpy))
    tool = tuple(draw(st.lists(st.floats(-0.2, 0.2), min_size=3, max_size=3)))
    return joints, tool


def write_urdf(path, joints, tool) -> None:
    links = "".join(f'  <link name="l{k}"/>\n' for k in range(len(joints) + 1)) + '  <link name="tool"/>\n'
    body = []
    for k, (kind, axis, xyz, rpy) in enumerate(joints):
        limit = '<limit lower="-2.5" upper="2.5" effort="1" velocity="1"/>' if kind != "continuous" else ""
        if kind == "prismatic":
            limit = '<limit lower="-0.3" upper="0.3" effort="1" velocity="1"/>'
        body.append(
            f'  <joint name="j{k}" type="{kind}"><parent link="l{k}"/><child link="l{k + 1}"/>'
            f'<origin xyz="{" ".join(map(repr, xyz))}" rpy="{" ".join(map(repr, rpy))}"/>'
            f'<axis xyz="{" ".join(map(repr, axis))}"/>{limit}</joint>\n'
        )
    body.append(f'  <joint name="tool_joint" type="fixed"><parent link="l{len(joints)}"/><child link="tool"/>'
                f'<origin xyz="{" ".join(map(repr, tool))}" rpy="0.1 0.2 0.3"/></joint>\n')
    path.write_text(f'<?xml version="1.0"?>\n<robot name="random">\n{links}{"".join(body)}</robot>\n')


SETTINGS = settings(max_examples=30, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


@SETTINGS
@given(chains())
def test_random_chain_round_trip_and_jacobian(tmp_path, chain):
    joints, tool = chain
    urdf = tmp_path / "random.urdf"
    write_urdf(urdf, joints, tool)
    robot = load_robot(str(urdf), "tool")
    param = parametrise(robot, 1)
    rng = np.random.default_rng(0)
    readings = robot.random_joint_positions(40, rng)
    model, reference = param.model(param.nominal), robot.chain_model
    for q in robot.configuration(readings):
        a, b = model.createData(), reference.createData()
        pin.framesForwardKinematics(model, a, q)
        pin.framesForwardKinematics(reference, b, q)
        assert np.allclose(a.oMf[robot.tool_frame_id].homogeneous, b.oMf[robot.tool_frame_id].homogeneous, atol=1e-12)
    assert np.all(np.abs(param.nominal[[p.unit == "m" and p.block == "joint" for p in param.parameters]]) < 5.0)

    phi = param.with_base_and_tool(param.nominal + rng.normal(0, 1e-3, param.size), pin.SE3.Identity(), [[0.05, 0.02, 0.03]])
    measurements = PositionMeasurements(readings[:8], np.zeros((8, 1, 3)), 1.0)
    bad = jacobian_mismatch(measurements, param, phi)
    assert not bad, bad


@settings(max_examples=15, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(chains())
# Found by hypothesis: the tool origin on the second axis stalled the closed-form start (fixed by several starts).
@example(chain=([("revolute", (0, 0, 1), (0.25, 0.0, 0.0), (0.0, 0.0, 0.0)),
                 ("revolute", (0, 1, 0), (0.0, 0.0, 0.25), (0.0, 0.0, 0.0))], (0.0, 0.0, 0.0)))
def test_random_chain_truth_recovered(tmp_path, chain):
    joints, tool = chain
    urdf = tmp_path / "random.urdf"
    write_urdf(urdf, joints, tool)
    robot = load_robot(str(urdf), "tool")
    rng = np.random.default_rng(1)
    truth = perturbed_truth(robot, rng)
    data = simulate_campaign(truth, 60, 0.0, rng)
    try:
        result = calibrate(robot, data, prior=None)
    except IdentifiabilityError:
        # Refused only when the marker really moves on a line (two slides along one axis, say).
        spread = np.linalg.svd(data.points[:, 0] - data.points[:, 0].mean(axis=0), compute_uv=False)
        assert spread[1] < 1e-3 * spread[0]
        return
    new = robot.random_joint_positions(100, rng)
    error = np.linalg.norm(result.predict(new) - truth.measure(new), axis=-1)
    assert error.max() < 1e-7, (error.max(), result.stages[-1].solver.message)
