"""Shared fixtures: the arms under test and a cache of loaded robots."""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

# One BLAS thread, as the pincal command line runs (before numpy is imported): the suite's matrices are small,
# and with two xdist workers on two cores, waiting BLAS threads make decompositions tens of times slower.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
import pytest  # noqa: E402

from pincal.model.robot import Robot, load_robot  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
#: Real data shipped with the repository (data/README.md: sources, licences).
DATA = REPO / "data"
#: Real data that states no licence and is not shipped (fanuc.csv, real UR calibrations): used where present.
SHARED_DATA = Path(os.environ.get("PINCAL_SHARED_DATA", REPO.parent / "shared" / "data"))
#: Set to a folder that does not exist, it hides the shared data from pincal's scripts and tests.
HIDE_SHARED = {"PINCAL_SHARED_DATA": "/nonexistent/pincal-shared-data"}
_NOT_COPIED = shutil.ignore_patterns(".git", ".venv", ".venv-newest", "out", "__pycache__", ".pytest_cache", ".hypothesis", "*.egg-info",
                                     "build", "dist", "site")


@pytest.fixture(scope="session")
def plain_clone(tmp_path_factory) -> Path:
    """The repository as a fresh clone has it, in a folder with no ``../shared`` beside it.

    Its ``.venv`` links to the running interpreter's environment, entry by
    entry (the same install), and its ``.venv/.installed`` stamp is fresh, so that
    ``make`` finds the environment set up and never touches it. Run things
    in it with :data:`HIDE_SHARED` in the environment, so that no lookup of
    the shared data finds it by another road either.
    """
    return make_plain_clone(tmp_path_factory.mktemp("plain") / "pincal")


def make_plain_clone(clone: Path) -> Path:
    """Copy the repository to ``clone`` as :func:`plain_clone` describes (a new one per call)."""
    shutil.copytree(REPO, clone, ignore=_NOT_COPIED, symlinks=True)
    (clone / ".venv").mkdir()
    for entry in Path(sys.prefix).iterdir():  # bin, lib, pyvenv.cfg...: the same environment
        if entry.name != ".installed":
            (clone / ".venv" / entry.name).symlink_to(entry)
    (clone / ".venv" / ".installed").touch()
    assert not (clone.parent / "shared").exists()
    return clone

#: (example-robot-data name, tool frame) of every arm the suite runs on.
ARMS = [
    ("ur10", "tool0"),
    ("panda", "panda_link8"),
    ("kinova", "j2s6s200_end_effector"),
    ("xarm7", "link7"),
    ("z1", "link06"),
    ("tiago", "arm_tool_link"),
    ("talos_arm", "gripper_left_base_link"),
    ("fanuc_r2000ic_165f", "tool0"),  # from pincal's robots/ folder
]

ARM_IDS = [name for name, _ in ARMS]


class RobotCache:
    """Loads each (source, tool frame) once per session."""

    def __init__(self) -> None:
        self._robots: dict[tuple[str, str], Robot] = {}

    def __call__(self, source: str, tool_frame: str) -> Robot:
        key = (str(source), tool_frame)
        if key not in self._robots:
            self._robots[key] = load_robot(source, tool_frame)
        return self._robots[key]


@pytest.fixture(scope="session")
def robots() -> RobotCache:
    """``robots(name, tool_frame)``: the cached :func:`pincal.model.robot.load_robot` result."""
    return RobotCache()


# A small arm with prismatic joints in the MIDDLE of the chain (DH link for j2,
# Hayati link for j4, parallel to the continuous j3), a fixed joint inside the
# chain, a continuous joint and an off-chain branch. None of the seven arms
# above has a prismatic joint after the first chain joint (tiago's torso is the
# root joint), so this exercises the alpha / beta columns of a prismatic link.
PRISMATIC_ARM_URDF = """<?xml version="1.0"?>
<robot name="prismatic_probe">
  <link name="world"/><link name="l1"/><link name="l1b"/><link name="l2"/><link name="l3"/>
  <link name="l4"/><link name="l5"/><link name="tool"/><link name="side"/>
  <joint name="j1" type="revolute"><parent link="world"/><child link="l1"/>
    <origin xyz="0.1 0 0.3" rpy="0 0 0.2"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="fix" type="fixed"><parent link="l1"/><child link="l1b"/>
    <origin xyz="0 0.05 0.1" rpy="0.1 0 0"/></joint>
  <joint name="j2" type="prismatic"><parent link="l1b"/><child link="l2"/>
    <origin xyz="0.2 0 0" rpy="0 1.5707963 0"/><axis xyz="0 0.6 0.8"/>
    <limit lower="0" upper="0.5" effort="1" velocity="1"/></joint>
  <joint name="side_j" type="revolute"><parent link="l2"/><child link="side"/>
    <origin xyz="0 0 0.1"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j3" type="continuous"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.3 0.1 0" rpy="0.3 0.2 0.1"/><axis xyz="1 0 0"/></joint>
  <joint name="j4" type="prismatic"><parent link="l3"/><child link="l4"/>
    <origin xyz="0.0 0.2 0.1" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="0.1" effort="1" velocity="1"/></joint>
  <joint name="j5" type="revolute"><parent link="l4"/><child link="l5"/>
    <origin xyz="0.1 0.0 0.1" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="t" type="fixed"><parent link="l5"/><child link="tool"/><origin xyz="0 0 0.1"/></joint>
</robot>
"""


@pytest.fixture(scope="session")
def prismatic_arm(tmp_path_factory):
    """A 5-joint R-P-R(continuous)-P-R arm with prismatic joints inside the chain."""
    path = tmp_path_factory.mktemp("urdf") / "prismatic_probe.urdf"
    path.write_text(PRISMATIC_ARM_URDF)
    robot = load_robot(str(path), "tool")
    assert [j.prismatic for j in robot.chain] == [False, True, False, True, False]
    return robot


def random_se3(rng: np.random.Generator, translation: float = 1.0) -> pin.SE3:
    """A uniformly random rotation and a translation uniform in [-translation, translation]^3.

    The same distribution as ``pin.SE3.Random()``, but driven by a seeded numpy
    generator so that every test is reproducible on its own.
    """
    quaternion = rng.normal(size=4)
    quaternion /= np.linalg.norm(quaternion)
    rotation = pin.Quaternion(*quaternion).toRotationMatrix()  # (w, x, y, z)
    return pin.SE3(rotation, rng.uniform(-translation, translation, 3))


def full_configuration(robot: Robot, joint_positions: np.ndarray) -> np.ndarray:
    """(N, model.nq) configurations of the FULL model: chain readings, other joints neutral."""
    return robot.full_configuration(joint_positions)


def frame_positions(model: pin.Model, frame_id: int, configurations: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N, K, 3) ``points`` (K, 3) given in frame ``frame_id``, in the model's root frame."""
    data = model.createData()
    out = np.empty((configurations.shape[0], points.shape[0], 3))
    for i, q in enumerate(configurations):
        pin.framesForwardKinematics(model, data, q)
        placement = data.oMf[frame_id]
        out[i] = points @ placement.rotation.T + placement.translation
    return out


def rms(errors: np.ndarray) -> float:
    """RMS of the 3D error norms."""
    return float(np.sqrt(np.mean(np.sum(np.asarray(errors) ** 2, axis=-1))))


def regular_targets(robot, count: int, rng: np.random.Generator) -> np.ndarray:
    """Random configurations inside the limits, away from singularities (smallest singular value >= 0.05).

    Near a singularity the nominal pose may lie beyond what the true robot
    reaches nearby; those rows are reported, and tested apart.
    """
    candidates = robot.random_joint_positions(3 * count, rng, 0.05)
    model, data = robot.chain_model, robot.chain_model.createData()
    keep = []
    for q, configuration in zip(candidates, robot.configuration(candidates)):
        pin.computeJointJacobians(model, data, configuration)
        pin.updateFramePlacements(model, data)
        jacobian = pin.getFrameJacobian(model, data, robot.tool_frame_id, pin.LOCAL_WORLD_ALIGNED)
        if np.linalg.svd(jacobian, compute_uv=False)[-1] >= 0.05:
            keep.append(q)
    assert len(keep) >= count
    return np.array(keep[:count])
