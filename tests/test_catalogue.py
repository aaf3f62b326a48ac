"""Robots from pincal's robots/ folder and per-robot default tool frames."""

import pytest

from pincal.model.catalogue import catalogue_urdf, default_tool_frame
from pincal.cli import main
from pincal.errors import RobotError
from pincal.model.robot import load_robot


def test_fanuc_from_the_catalogue():
    robot = load_robot("fanuc_r2000ic_165f")
    assert robot.urdf_path == catalogue_urdf("fanuc_r2000ic_165f")
    assert robot.joint_names == tuple(f"joint_{i}" for i in range(1, 7))
    assert robot.tool_frame == "tool0"


@pytest.mark.parametrize("name, frame", [("ur10", "tool0"), ("panda", "panda_link8"), ("tiago", "arm_tool_link")])
def test_default_tool_frames_exist(name, frame):
    assert default_tool_frame(name) == frame
    assert load_robot(name).tool_frame == frame


def test_no_default_tool_frame():
    assert default_tool_frame("so100") is None
    with pytest.raises(RobotError, match="no default tool frame for 'so100'"):
        load_robot("so100")


def test_identify_without_tool(capsys):
    assert main(["identify", "fanuc_r2000ic_165f"]) == 0
    assert '"identifiable_parameters": 27' in capsys.readouterr().out
