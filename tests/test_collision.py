"""Self-collision checks and collision-free simulated campaigns."""

import numpy as np
import pinocchio as pin
import pytest

from pincal.model.collision import self_collision
from pincal.errors import RobotError
from pincal.campaigns.simulate import free_joint_positions


@pytest.mark.parametrize("name, tool", [("ur10", "tool0"), ("panda", "panda_link8"), ("kinova", "j2s6s200_end_effector"),
                                        ("z1", "link06")])
def test_free_configurations_are_free(robots, name, tool):
    robot = robots(name, tool)
    checker = self_collision(robot)
    assert len(checker.geometry.collisionPairs) > 0
    free = free_joint_positions(robot, 30, np.random.default_rng(0), 0.05, checker)
    assert free.shape == (30, robot.n_joints) and checker.is_free(free).all()
    data, geometry_data = robot.model.createData(), checker.geometry.createData()
    for q in robot.full_configuration(free):
        assert not pin.computeCollisions(robot.model, data, checker.geometry, geometry_data, q, False)


def test_folded_arm_collides(robots):
    """The UR10 with its elbow folded onto itself is refused."""
    robot = robots("ur10", "tool0")
    checker = self_collision(robot)
    folded = np.array([[0.0, -1.57, 3.1, 0.0, 0.0, 0.0]])
    assert not checker.is_free(folded)[0]
    assert checker.is_free(np.zeros((1, 6)))[0]


def test_missing_meshes(tmp_path):
    from pincal.model.robot import load_robot

    text = (load_robot("ur10").urdf_path.read_text()
            .replace("package://example-robot-data/robots/ur_description", "package://nowhere"))
    urdf = tmp_path / "ur10.urdf"
    urdf.write_text(text)
    with pytest.raises(RobotError, match="cannot load its collision meshes"):
        self_collision(load_robot(str(urdf), "tool0"))


def test_simulate_instruments(tmp_path, capsys):
    from pincal.cli import main
    from pincal.io.measurements_csv import read_measurements
    from pincal.model.robot import load_robot

    assert main(["simulate", "panda", "--n", "30", "--instrument", "camera", "--out", str(tmp_path / "c.csv")]) == 0
    table = read_measurements(tmp_path / "c.csv", load_robot("panda").joint_names)
    assert table.orientations is not None and np.allclose(np.linalg.norm(table.orientations[:, 0], axis=1), 1.0)
    assert main(["simulate", "ur10", "--n", "20", "--instrument", "mocap", "--markers", "3",
                 "--out", str(tmp_path / "m.csv")]) == 0
    assert read_measurements(tmp_path / "m.csv", load_robot("ur10").joint_names).n_markers == 3
    out = capsys.readouterr().out
    assert "camera on a marker board" in out and "collision-free" in out
