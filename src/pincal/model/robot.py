"""Robot and chain: a Pinocchio model and the joints from its root to the tool.

A :class:`Robot` is loaded from a URDF file (or an example-robot-data name)
as a fixed-base Pinocchio model. The *chain* is every movable joint on the
path from the URDF root to the tool frame; joints elsewhere (fingers, head,
wheels) are locked at their neutral value and ignored. Fixed joints are
frames in Pinocchio and are composed into the next movable joint's
placement, so they need no special handling.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.model.catalogue import catalogue_urdf, default_tool_frame
from pincal.errors import RobotError
from pincal.io.urdf_document import UrdfDocument, check_robot_description

if TYPE_CHECKING:
    from pincal.io.xacro_file import XacroExpansion

_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
_CONTINUOUS = {
    "JointModelRUBX",
    "JointModelRUBY",
    "JointModelRUBZ",
    "JointModelRevoluteUnboundedUnaligned",
}
_PRISMATIC = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
class ChainJoint:
    """One movable joint of the chain.

    Attributes:
        name: Joint name, exactly as in the URDF.
        index: Joint index in the chain model (1-based, Pinocchio convention).
        prismatic: True for a prismatic joint (reading in [m]), else revolute [rad].
        continuous: True for a continuous joint (Pinocchio nq = 2: cos, sin).
        axis: Unit joint axis expressed in the joint frame.
        lower: Lower joint limit [rad] or [m] (-inf for continuous joints).
        upper: Upper joint limit [rad] or [m] (+inf for continuous joints).
    """

    name: str
    index: int
    prismatic: bool
    continuous: bool
    axis: np.ndarray
    lower: float
    upper: float

    @property
    def unit(self) -> str:
        return "m" if self.prismatic else "rad"


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
class Robot:
    """A fixed-base robot reduced to its measured chain.

    Attributes:
        source: The URDF path (or robot name) as the user gave it.
        urdf_path: The URDF file the model was built from.
        urdf: That file as read, once: the model was built from these bytes,
            and exports splice into them.
        model: Full Pinocchio model of the URDF (every joint).
        chain_model: Pinocchio model holding only the chain joints, in chain
            order (joint ``k + 1`` is ``chain[k]``); off-chain joints locked at
            their neutral value.
        chain: The chain joints from the root to the tool.
        tool_frame: Name of the tool frame (a link or any URDF frame).
        tool_frame_id: Frame index of the tool frame in ``chain_model``.
        xacro: For a robot described in xacro, the expansion (its arguments,
            package folders and the files it read); ``urdf`` is the expanded URDF.
    """

    source: str
    urdf_path: Path
    urdf: UrdfDocument
    model: pin.Model
    chain_model: pin.Model
    chain: tuple[ChainJoint, ...]
    tool_frame: str
    tool_frame_id: int
    xacro: XacroExpansion | None = None

    @property
    def input_files(self) -> tuple[Path, ...]:
        """Every file the description was read from (the URDF or xacro, and what a xacro included)."""
        return (self.urdf_path, *(self.xacro.includes if self.xacro else ()))

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.chain)

    @property
    def n_joints(self) -> int:
        return len(self.chain)

    def nominal_placements(self) -> list[pin.SE3]:
        """The chain's joint placements (parent joint -> joint) of the URDF."""
        return [self.chain_model.jointPlacements[j.index] for j in self.chain]

    @property
    def tool_in_last_joint(self) -> pin.SE3:
        """Placement of the tool frame in the last chain joint's frame."""
        return self.chain_model.frames[self.tool_frame_id].placement

    def configuration(self, joint_positions: np.ndarray) -> np.ndarray:
        """Chain-model configurations from joint readings.

        Args:
            joint_positions: (N, n) readings [rad] / [m] in chain order.

        Returns:
            (N, chain_model.nq) Pinocchio configurations (continuous joints
            as cos, sin).
        """
        return self._configuration(self.chain_model, [j.index for j in self.chain], joint_positions)

    def full_configuration(self, joint_positions: np.ndarray) -> np.ndarray:
        """(N, model.nq) configurations of the full model: chain readings, other joints neutral."""
        ids = [self.model.getJointId(j.name) for j in self.chain]
        return self._configuration(self.model, ids, joint_positions)

    def _configuration(self, model: pin.Model, joint_ids: list[int], joint_positions: np.ndarray) -> np.ndarray:
        readings = np.atleast_2d(np.asarray(joint_positions, dtype=float))
        q = np.tile(pin.neutral(model), (readings.shape[0], 1))
        for k, (joint, index) in enumerate(zip(self.chain, joint_ids)):
            iq = model.idx_qs[index]
            if joint.continuous:
                q[:, iq] = np.cos(readings[:, k])
                q[:, iq + 1] = np.sin(readings[:, k])
            else:
                q[:, iq] = readings[:, k]
        return q

    def random_joint_positions(self, n: int, rng: np.random.Generator, margin: float = 0.0) -> np.ndarray:
        """Uniform random readings inside the joint limits (continuous: [-pi, pi]).

        Args:
            n: Number of configurations.
            rng: Random generator (seed it for reproducible results).
            margin: Fraction of each joint range kept free at both ends.
        """
        lower = np.array([max(j.lower, -np.pi) for j in self.chain])
        upper = np.array([min(j.upper, np.pi) for j in self.chain])
        span = upper - lower
        return rng.uniform(lower + margin * span, upper - margin * span, size=(n, self.n_joints))


def resolve_urdf(source: str) -> Path:
    """The URDF file for a path or an example-robot-data robot name.

    ``source`` is a path if it looks like one (a ``.urdf`` / ``.xml`` / ``.xacro`` suffix,
    a directory separator) or names an existing file; otherwise it is a
    robot name, even if a folder of that name is in the working directory.
    """
    path = Path(source)
    if path.suffix.lower() in (".urdf", ".xml", ".xacro") or os.sep in source or path.is_file():
        if path.is_dir():
            raise RobotError(f"robot file '{source}' is a directory, not a URDF file")
        if not path.is_file():
            raise RobotError(f"robot file '{source}' does not exist")
        return path
    found = catalogue_urdf(source)
    if found is not None:
        return found
    try:
        return _example_robot_data_urdf(source)
    except RobotError as exc:
        if path.is_dir():
            raise RobotError(f"{exc} ('{source}' here is a directory, not a URDF file)") from None
        raise


def _example_robot_data_urdf(name: str) -> Path:
    import example_robot_data
    from example_robot_data.robots_loader import ROBOTS

    loader = ROBOTS.get(name)
    if loader is None or not getattr(loader, "urdf_filename", None):
        raise RobotError(
            f"unknown robot '{name}': not a file and not an example-robot-data name "
            f"(for instance: {', '.join(sorted(n for n in ROBOTS if n.startswith(('ur', 'panda', 'tiago'))))})"
        )
    relative = os.path.join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    return Path(example_robot_data.getModelPath(relative)) / relative


def read_description(urdf_path: Path, xacro_args: Sequence[tuple[str, str]] = (),
                     package_dirs: Sequence[str | os.PathLike] = ()) -> tuple[UrdfDocument, XacroExpansion | None]:
    """The URDF document of a ``.urdf`` file, or of a ``.xacro`` file expanded with ``xacro_args``.

    Raises:
        RobotError: xacro arguments given for a file that is not xacro, or
            what :meth:`UrdfDocument.read` and :func:`expand_xacro` raise.
    """
    if Path(urdf_path).suffix.lower() != ".xacro":  # robot.urdf.xacro too; the xacro module only for xacro files
        if xacro_args:
            raise RobotError(f"--xacro-arg given, but {urdf_path.name} is not a xacro file (*.xacro)")
        return UrdfDocument.read(urdf_path), None
    from pincal.io.xacro_file import expand_xacro

    expansion = expand_xacro(urdf_path, xacro_args, package_dirs)
    document = UrdfDocument.parse(expansion.urdf, str(urdf_path))
    return replace(document, provenance=expansion.note), expansion


def load_robot(source: str | os.PathLike, tool_frame: str | None = None, *,
               xacro_args: Sequence[tuple[str, str]] = (), package_dirs: Sequence[str | os.PathLike] = ()) -> Robot:
    """Load a robot and the chain from its URDF root to ``tool_frame``.

    Args:
        source: URDF or xacro path, example-robot-data name (``"ur10"``, ``"panda"``...)
            or a robot of pincal's ``robots/`` folder (``"fanuc_r2000ic_165f"``).
        tool_frame: The frame (link or URDF frame) that carries the markers;
            for a known robot name, its default (``robots/defaults.json``).
        xacro_args: For a ``.xacro`` file, its arguments as ``(NAME, VALUE)``
            pairs (``xacro FILE NAME:=VALUE``).
        package_dirs: Folders holding ROS packages, for a xacro's ``$(find PKG)``.

    Raises:
        RobotError: The file is missing or malformed (or its xacro does not
            expand), the frame is unknown or fixed to the root, or a chain
            joint is not revolute / prismatic.
    """
    source = str(source)
    urdf_path = resolve_urdf(source)
    if tool_frame is None:
        tool_frame = default_tool_frame(source)
        if tool_frame is None:
            raise RobotError(f"no default tool frame for '{source}': name the frame that carries the markers (--tool)")
    document, expansion = read_description(urdf_path, xacro_args, package_dirs)
    check_robot_description(document)
    model = _build_model(document)
    if not model.existFrame(tool_frame):
        raise RobotError(f"{urdf_path.name}: no frame or link named '{tool_frame}' ({_nearest_frames(model, tool_frame)})")
    path = _chain_path(model, model.getFrameId(tool_frame), urdf_path)
    chain_model = _reduced_model(model, path)
    chain = tuple(_chain_joint(chain_model, k + 1, urdf_path) for k in range(len(path)))
    return Robot(
        source=source,
        urdf_path=urdf_path,
        urdf=document,
        model=model,
        chain_model=chain_model,
        chain=chain,
        tool_frame=tool_frame,
        tool_frame_id=chain_model.getFrameId(tool_frame),
        xacro=expansion,
    )


def _nearest_frames(model: pin.Model, name: str, count: int = 5) -> str:
    """The frame names closest in spelling to ``name``, or the chain ends (leaf links) when none is close."""
    import difflib

    names = list(dict.fromkeys(f.name for f in model.frames if f.name != "universe"))
    close = difflib.get_close_matches(name, names, n=count, cutoff=0.5)
    if close:
        return "nearest: " + ", ".join(close)
    parents = {f.parentFrame for f in model.frames}
    leaves = [f.name for i, f in enumerate(model.frames) if i not in parents and f.type == pin.FrameType.BODY]
    return "links at the ends of the tree: " + ", ".join(leaves[:count * 2]) + (" ..." if len(leaves) > count * 2 else "")


def _build_model(document: UrdfDocument) -> pin.Model:
    """Pinocchio's model of the document's bytes; the C++ parser's own messages go into the error."""
    from pincal.model.native_stderr import captured_stderr

    failure = None
    with captured_stderr() as printed:
        try:
            model = pin.buildModelFromXML(document.text)
        except Exception as exc:  # Pinocchio raises ValueError / RuntimeError with multi-line text
            failure = exc
    if failure is not None:
        reason = printed.first_error() or " ".join(str(failure).split()) or type(failure).__name__
        raise RobotError(f"{document.source}: cannot build a robot model: {reason}")
    return model


def _chain_path(model: pin.Model, frame_id: int, urdf_path: Path) -> list[int]:
    joint = model.frames[frame_id].parentJoint
    path = []
    while joint > 0:
        path.append(joint)
        joint = model.parents[joint]
    if not path:
        raise RobotError(
            f"{urdf_path.name}: frame '{model.frames[frame_id].name}' is fixed to the root: no joint moves it"
        )
    return path[::-1]


def _reduced_model(model: pin.Model, path: list[int]) -> pin.Model:
    locked = [j for j in range(1, model.njoints) if j not in path]
    if not locked:
        return pin.Model(model)
    return pin.buildReducedModel(model, locked, pin.neutral(model))


def _chain_joint(model: pin.Model, index: int, urdf_path: Path) -> ChainJoint:
    jmodel = model.joints[index]
    kind = jmodel.shortname()
    name = model.names[index]
    if kind not in _REVOLUTE | _CONTINUOUS | _PRISMATIC:
        raise RobotError(
            f"{urdf_path.name}: joint '{name}' is a {kind.removeprefix('JointModel')} joint; "
            "only revolute, continuous and prismatic joints can be calibrated"
        )
    data = jmodel.createData()
    jmodel.calc(data, pin.neutral(model)[jmodel.idx_q : jmodel.idx_q + jmodel.nq])
    subspace = np.array(data.S).reshape(6)
    prismatic = kind in _PRISMATIC
    axis = subspace[:3] if prismatic else subspace[3:]
    axis = axis / np.linalg.norm(axis)
    continuous = kind in _CONTINUOUS
    iq = model.idx_qs[index]
    lower = -np.inf if continuous else float(model.lowerPositionLimit[iq])
    upper = np.inf if continuous else float(model.upperPositionLimit[iq])
    return ChainJoint(name, index, prismatic, continuous, axis, lower, upper)
