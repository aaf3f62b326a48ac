"""A URDF file read once: its bytes, checked, and the joint origins they hold.

pincal reads a robot's URDF once (:meth:`UrdfDocument.read`); the robot
model is built from those bytes and the exporter splices the calibrated
origins into the same bytes, so an edit of the file during a fit cannot
reach the output.

:func:`check_robot_description` finds, before Pinocchio's URDF parser sees
the text, what would make that parser fail with messages on the process's
stderr (or build a model that later breaks: a zero joint axis, limits with
lower > upper), and says it in one line with the element and its line.
Documents with an internal DTD subset (``<!DOCTYPE robot [...]>``) are
refused: their entities can hide markup that the text splice and the C++
parser would each read differently.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import field
from pathlib import Path

import numpy as np
import pinocchio
from lxml import etree

from pincal.records import dataclass
from pincal.errors import DataError, RobotError
from pincal.io.guarded import read_bytes
from pincal.io.urdf_text import decode_urdf, parse_robot_xml, patch_joint_origins, robot_joints

__all__ = ["UrdfDocument", "check_robot_description"]

_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
_MOVING = ("revolute", "continuous", "prismatic", "planar")
#: Largest origin coordinate accepted [m] (the data's bound: far beyond any robot).
MAX_ORIGIN = 1e6


@dataclass(frozen=True, eq=False)
class UrdfDocument:
    """One URDF, read once.

    Attributes:
        source: Where it was read from (for messages).
        data: The bytes as read.
        joint_origins: Each ``<joint>`` child of ``<robot>``: its ``<origin>``
            as an SE3, parent link frame -> joint frame [m] (missing: identity).
        joint_lines: Each joint's line in the file.
        encoding: The encoding the XML declaration names (None: UTF-8).
        provenance: Where the text came from when it is not the file as
            written (a xacro expansion): every edited copy carries it as a comment.
        root: The ``<robot>`` element ``data`` parses to (read only: the checks and the
            splice walk it instead of parsing the bytes again).
    """

    source: str
    data: bytes
    joint_origins: Mapping[str, pinocchio.SE3]
    joint_lines: Mapping[str, int]
    encoding: str | None = None
    provenance: str | None = None
    root: etree._Element | None = field(default=None, repr=False)

    @classmethod
    def read(cls, path: str | Path) -> "UrdfDocument":
        """Read and parse ``path`` (one read)."""
        path = Path(path)
        try:
            data = read_bytes(path, str(path), "URDF")
        except DataError as exc:
            raise RobotError(str(exc)) from None
        return cls.parse(data, str(path))

    @classmethod
    def parse(cls, data: bytes, source: str = "<urdf>") -> "UrdfDocument":
        """Parse URDF bytes: well-formed XML, a ``<robot>`` root, no internal DTD subset, readable origins."""
        root = parse_robot_xml(data, source)
        joints = robot_joints(root, source)
        origins = {}
        for name, joint in joints.items():
            origin = joint.find("origin")
            attrib = {} if origin is None else origin.attrib
            at = _at(source, origin if origin is not None else joint)
            xyz = _vector(attrib.get("xyz"), f"{at}: joint {name!r}: origin xyz", MAX_ORIGIN)
            rpy = _vector(attrib.get("rpy"), f"{at}: joint {name!r}: origin rpy", MAX_ORIGIN)
            origins[name] = pinocchio.SE3(pinocchio.rpy.rpyToMatrix(rpy), xyz)
        lines = {name: joint.sourceline for name, joint in joints.items()}
        return cls(source, data, origins, lines, root.getroottree().docinfo.encoding, root=root)

    @property
    def text(self) -> str:
        """The document decoded (for Pinocchio's parser, which takes text)."""
        return decode_urdf(self.data, self.encoding, self.source)[2]

    def patched(self, origins: Mapping[str, pinocchio.SE3], note: str | None = None) -> bytes:
        """These bytes with the given joint origins (and ``note`` as a comment after ``<robot>``, after the
        :attr:`provenance`) spliced in, checked to read back as intended.

        Raises:
            RobotError: A joint is unknown, or the edited text does not parse
                back to the same joints with exactly these origins (then nothing
                should be written).
        """
        note = "; ".join(n for n in (self.provenance, note) if n) or None
        data = patch_joint_origins(self.data, origins, self.source, note, root=self.root)
        try:
            edited = UrdfDocument.parse(data, self.source)
        except RobotError as exc:
            raise RobotError(f"{self.source}: the edited URDF would not be valid ({exc}); nothing written") from None
        if list(edited.joint_origins) != list(self.joint_origins):
            raise RobotError(f"{self.source}: the edited URDF would not hold the same joints; nothing written")
        for name, placement in edited.joint_origins.items():
            wanted = origins.get(name, self.joint_origins[name])
            if not placement.isApprox(wanted, 1e-9):
                raise RobotError(f"{self.source}: the edited URDF would not hold joint {name!r}'s origin; nothing written")
        return data


def check_robot_description(document: UrdfDocument) -> None:
    """Refuse what Pinocchio's URDF parser would choke on, or turn into a model that breaks later.

    Checked: links named once; every joint of a known type, with a parent and
    a child that are links of the file; axes of three finite numbers, not
    zero; limits of finite numbers with lower <= upper. Origins are checked
    by :meth:`UrdfDocument.parse`.

    Raises:
        RobotError: ``FILE, line N: joint 'name': what is wrong``.
    """
    source = document.source
    root = parse_robot_xml(document.data, source) if document.root is None else document.root
    links: set[str] = set()
    for link in root.iterchildren("link"):
        name = link.get("name")
        if name is None:
            raise RobotError(f"{_at(source, link)}: a link has no name")
        if name in links:
            raise RobotError(f"{_at(source, link)}: link {name!r} is defined more than once")
        links.add(name)
    for name, joint in robot_joints(root, source).items():
        where = f"{_at(source, joint)}: joint {name!r}"
        kind = joint.get("type")
        if kind not in _JOINT_TYPES:
            raise RobotError(f"{where}: type {kind!r} is not one of {', '.join(_JOINT_TYPES)}")
        for role in ("parent", "child"):
            element = joint.find(role)
            link = None if element is None else element.get("link")
            if link is None:
                raise RobotError(f"{where}: no <{role} link=...>")
            if link not in links:
                raise RobotError(f"{_at(source, element)}: joint {name!r}: {role} link {link!r} is not a link of the file")
        axis = joint.find("axis")
        if axis is not None and kind in _MOVING:
            values = _vector(axis.get("xyz", "1 0 0"), f"{_at(source, axis)}: joint {name!r}: axis xyz")
            if not np.any(values):
                raise RobotError(f"{_at(source, axis)}: joint {name!r}: the axis is zero (0 0 0)")
        limit = joint.find("limit")
        if limit is not None:
            _check_limit(limit, kind, f"{_at(source, limit)}: joint {name!r}")


def _check_limit(limit: etree._Element, kind: str, where: str) -> None:
    bounds = {}
    for key in ("lower", "upper", "effort", "velocity"):
        text = limit.get(key)
        if text is None:
            continue
        try:
            bounds[key] = float(text)
        except ValueError:
            raise RobotError(f"{where}: limit {key}={text!r} is not a number{_xacro_hint(text)}") from None
        if not math.isfinite(bounds[key]):
            raise RobotError(f"{where}: limit {key}={text!r} is not finite")
    if kind in ("revolute", "prismatic") and bounds.get("lower", 0.0) > bounds.get("upper", 0.0):
        raise RobotError(f"{where}: limit lower={limit.get('lower')} is above upper={limit.get('upper')}")


def _vector(text: str | None, where: str, bound: float | None = None) -> np.ndarray:
    try:
        values = [float(v) for v in (text or "0 0 0").split()]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise RobotError(f"{where}={text!r}: expected three finite numbers{_xacro_hint(text or '')}")
    if bound is not None and max(abs(v) for v in values) > bound:
        raise RobotError(f"{where}={text!r}: beyond any robot (magnitudes above {bound:g} are refused)")
    return np.array(values)


def _xacro_hint(text: str) -> str:
    return " (an unexpanded xacro expression: run xacro first)" if "${" in text or "$(" in text else ""


def _at(source: str, element: etree._Element) -> str:
    return f"{source}, line {element.sourceline}"
