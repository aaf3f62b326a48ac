"""Write identified inertials and joint friction into the user's own URDF, losslessly.

The same splice as the joint-origin export (:mod:`pincal.io.urdf_export`):
the file is edited, not regenerated. For each link given, its
``<inertial>`` gets ``<origin xyz="c" rpy="0 0 0"/>`` (the centre of mass
in the link frame [m]), ``<mass value="m"/>`` [kg] and ``<inertia ixx=...
izz=.../>`` [kg m^2] (about the centre of mass, in the link frame's axes);
elements it lacks are added, a link without ``<inertial>`` gets one. For
each joint given, ``<dynamics damping="f_v" friction="f_c"/>`` [N m s/rad,
N m] is set or added. Every other byte of the file is kept. The edited
text is parsed back and must hold exactly these values and the same
joints and joint origins, or nothing is returned.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import field

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.errors import RobotError
from pincal.io.urdf_document import UrdfDocument, decode_urdf, parse_robot_xml, robot_joints

# The token scanner and attribute splicer of the joint-origin export, shared so that both writers
# read a file's text the same way.
from pincal.io.urdf_text import ATTRIBUTE, TOKEN, format_numbers, set_attributes


@dataclass
class _Element:
    """A start tag in the text, its children of interest, and where its content ends."""

    start: re.Match
    children: dict[str, re.Match] = field(default_factory=dict)
    inertial: "_Element | None" = None
    end: int | None = None  # offset of its end tag (None for an empty element)


def inertial_values(inertia: pin.Inertia) -> dict[str, dict[str, str]]:
    """The attribute texts of an ``<inertial>``'s ``origin``, ``mass`` and ``inertia`` for ``inertia``
    (about the link frame origin, in the link frame)."""
    if not inertia.mass > 0:
        raise RobotError(f"cannot write an inertial of mass {inertia.mass:g} kg (URDF masses are positive)")
    c = np.asarray(inertia.lever)
    i = np.asarray(inertia.inertia)
    moments = {"ixx": i[0, 0], "ixy": i[0, 1], "ixz": i[0, 2], "iyy": i[1, 1], "iyz": i[1, 2], "izz": i[2, 2]}
    return {
        "origin": {"xyz": format_numbers(c), "rpy": "0 0 0"},
        "mass": {"value": format_numbers(np.array([inertia.mass]))},
        "inertia": {k: format_numbers(np.array([v])) for k, v in moments.items()},
    }


def patch_inertials(document: UrdfDocument, inertials: Mapping[str, pin.Inertia],
                    dynamics: Mapping[str, tuple[float, float]] | None = None, note: str | None = None) -> bytes:
    """``document``'s bytes with the given links' inertials and joints' ``<dynamics>`` set, checked.

    Args:
        inertials: Link name -> its inertia about the link frame origin, in the link frame.
        dynamics: Joint name -> (damping [N m s/rad], friction [N m]).
        note: A comment put after the ``<robot>`` start tag.

    Raises:
        RobotError: An unknown link or joint, a non-positive mass, or an edit that does not read back.
    """
    dynamics = dynamics or {}
    source = document.source
    root = parse_robot_xml(document.data, source)
    links = [link.get("name") for link in root.iterchildren("link")]
    joints = robot_joints(root, source)
    for name in inertials:
        if name not in links:
            raise RobotError(f"{source}: link {name!r} not found in the URDF")
    for name in dynamics:
        if name not in joints:
            raise RobotError(f"{source}: joint {name!r} not found in the URDF")
    bom, encoding, text = decode_urdf(document.data, root.getroottree().docinfo.encoding, source)
    elements = _scan(text)
    found = [(kind, _name(e)) for kind, e in elements]
    expected = [("link", n) for n in links] + [("joint", n) for n in joints]
    if sorted(found, key=str) != sorted(expected, key=str):
        raise RobotError(f"{source}: cannot locate the links and joints in the file text")
    edits = []
    for kind, element in elements:
        name = _name(element)
        if kind == "link" and name in inertials:
            edits += _inertial_edits(text, element, inertial_values(inertials[name]))
        elif kind == "joint" and name in dynamics:
            damping, friction = dynamics[name]
            values = {"damping": format_numbers(np.array([damping])), "friction": format_numbers(np.array([friction]))}
            edits += _child_edits(text, element, "dynamics", values)
    if note is not None:
        from pincal.io.urdf_text import note_edit

        edits.append(note_edit(text, note))
    for start, end, replacement in sorted(edits, key=lambda e: (e[0], e[1]), reverse=True):
        text = text[:start] + replacement + text[end:]
    data = bom + text.encode(encoding)
    _check(document, data, inertials, dynamics)
    return data


def _scan(text: str) -> list[tuple[str, _Element]]:
    """The ``<link>`` and ``<joint>`` children of the root, with their ``inertial`` / ``dynamics`` children."""
    out: list[tuple[str, _Element]] = []
    stack: list[tuple[str, _Element | None]] = []
    for token in TOKEN.finditer(text):
        if token["end"] is not None:
            tag, element = stack.pop()
            if element is not None:
                element.end = token.start()
            continue
        name = token["start"]
        if name is None:
            continue
        depth = len(stack)
        element = None
        if depth == 1 and name in ("link", "joint"):
            element = _Element(token)
            out.append((name, element))
        elif depth == 2 and stack[1][1] is not None:
            parent = stack[1][1]
            if name == "inertial" and stack[1][0] == "link" and parent.inertial is None:
                element = _Element(token)
                parent.inertial = element
            elif name == "dynamics" and stack[1][0] == "joint":
                parent.children.setdefault("dynamics", token)
        elif depth == 3 and stack[2][0] == "inertial" and stack[2][1] is not None:
            stack[2][1].children.setdefault(name, token)
        if not token["empty"]:
            stack.append((name, element))
    return out


def _name(element: _Element) -> str | None:
    for match in ATTRIBUTE.finditer(element.start[0]):
        if match["name"] == "name":
            import html

            return html.unescape(match["value"])
    return None


def _inertial_edits(text: str, link: _Element, values: dict[str, dict[str, str]]) -> list[tuple[int, int, str]]:
    if link.inertial is None:
        body = "".join(f"<{tag}" + "".join(f' {k}="{v}"' for k, v in attrs.items()) + "/>"
                       for tag, attrs in values.items())
        return _insert_child(text, link, f"<inertial>{body}</inertial>")
    edits = []
    for tag, attrs in values.items():
        edits += _child_edits(text, link.inertial, tag, attrs)
    return edits


def _child_edits(text: str, parent: _Element, tag: str, values: dict[str, str]) -> list[tuple[int, int, str]]:
    child = parent.children.get(tag)
    if child is not None:
        return [(child.start(), child.end(), set_attributes(child[0], values))]
    return _insert_child(text, parent, f"<{tag}" + "".join(f' {k}="{v}"' for k, v in values.items()) + "/>")


def _insert_child(text: str, parent: _Element, new: str) -> list[tuple[int, int, str]]:
    """Put ``new`` as the parent's first child, indented as its next sibling is (or one step in)."""
    tag = parent.start
    if tag["empty"]:
        opened = re.sub(r"\s*/>\Z", ">", tag[0])
        closing = f"</{tag['start']}>"
        return [(tag.start(), tag.end(), f"{opened}{new}{closing}")]
    following = text[tag.end():text.find("<", tag.end())]
    indent = re.search(r"\r?\n[ \t]*\Z", following)
    return [(tag.end(), tag.end(), (indent[0] if indent else "") + new)]


def _check(document: UrdfDocument, data: bytes, inertials: Mapping[str, pin.Inertia],
           dynamics: Mapping[str, tuple[float, float]]) -> None:
    """The edited bytes parse, keep the joints and their origins, and hold exactly the values written."""
    from pincal.dynamics.bodies import read_inertials

    source = document.source
    try:
        edited = UrdfDocument.parse(data, source)
    except RobotError as exc:
        raise RobotError(f"{source}: the edited URDF would not be valid ({exc}); nothing written") from None
    if list(edited.joint_origins) != list(document.joint_origins) or any(
            not edited.joint_origins[k].isApprox(v, 1e-12) for k, v in document.joint_origins.items()):
        raise RobotError(f"{source}: the edited URDF would not keep the joints' origins; nothing written")
    read = read_inertials(data, source)
    for name, inertia in inertials.items():
        if name not in read or not np.allclose(read[name].toDynamicParameters(), inertia.toDynamicParameters(),
                                               rtol=1e-12, atol=1e-15):
            raise RobotError(f"{source}: the edited URDF would not hold link {name!r}'s inertial; nothing written")
    root = parse_robot_xml(data, source)
    joints = robot_joints(root, source)
    for name, (damping, friction) in dynamics.items():
        element = joints[name].find("dynamics")
        if element is None or float(element.get("damping")) != damping or float(element.get("friction")) != friction:
            raise RobotError(f"{source}: the edited URDF would not hold joint {name!r}'s dynamics; nothing written")
