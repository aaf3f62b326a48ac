"""Issue-level check of the corrected URDF: only chain joint origins change; it reloads exactly."""

import difflib
import re

import numpy as np
import pinocchio as pin
import pytest

from pincal.fit.calibration import calibrate
from pincal.model.robot import load_robot
from pincal.campaigns.simulate import perturbed_truth, simulate_campaign

CASES = [("xarm7", "link7", "<ros2_control"), ("ur5", "tool0", "<transmission"), ("panda", "panda_link8", "<mimic")]


@pytest.mark.parametrize("name, tool, tag", CASES)
def test_calibrated_urdf_changes_only_chain_origins(robots, tmp_path, name, tool, tag):
    source = robots(name, tool).urdf_path.read_text()
    assert tag in source
    edited = source.replace("</robot>", '  <!-- a comment of the integrator -->\n  <acme:probe xmlns:acme="urn:acme" id="7"/>\n</robot>')
    urdf = tmp_path / f"{name}.urdf"
    urdf.write_text(edited)
    robot = load_robot(str(urdf), tool)
    rng = np.random.default_rng(0)
    result = calibrate(robot, simulate_campaign(perturbed_truth(robot, rng), 60, 10e-6, rng))
    out = tmp_path / f"{name}_calibrated.urdf"
    result.write_urdf(out)
    assert urdf.read_text() == edited  # the input is never touched

    before, after = edited.splitlines(), out.read_text().splitlines()
    chain = set(robot.joint_names)
    owner, owners = None, []
    for line in before:
        match = re.search(r'<joint\b[^>]*\bname="([^"]+)"', line)
        owner = match.group(1) if match else owner
        owners.append(owner)
    changed = set()
    for op, i1, i2, j1, j2 in difflib.SequenceMatcher(a=before, b=after, autojunk=False).get_opcodes():
        if op == "equal":
            continue
        assert op == "replace" and i2 - i1 == j2 - j1
        for i in range(i1, i2):
            assert before[i].lstrip().startswith("<origin") and owners[i] in chain, before[i]
            changed.add(owners[i])
    assert changed and changed <= chain
    for marker in ("a comment of the integrator", "<acme:probe", tag, "package://"):
        assert out.read_text().count(marker) == edited.count(marker)

    reloaded = load_robot(str(out), tool)
    model = result.chain_model()
    for q in reloaded.configuration(robot.random_joint_positions(100, rng)):
        a, b = reloaded.chain_model.createData(), model.createData()
        pin.framesForwardKinematics(reloaded.chain_model, a, q)
        pin.framesForwardKinematics(model, b, q)
        assert np.linalg.norm(a.oMf[reloaded.tool_frame_id].translation - b.oMf[robot.tool_frame_id].translation) < 1e-9
