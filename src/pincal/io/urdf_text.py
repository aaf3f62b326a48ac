"""A URDF as text: parsed and checked as the XML parser reads it, and edited by splicing, losslessly.

lxml checks that the file is well formed and tells which joints exist, but
re-serialising an lxml tree is not lossless (it moves ``xmlns`` declarations
before other attributes, rewrites ``" />"`` as ``"/>"``, drops the line
breaks between top-level comments and rewrites the XML declaration). So new
attribute values are spliced into the original text, and every byte outside
the edited tags is kept. Documents with an internal DTD subset are refused.

A joint's ``<origin xyz="x y z" rpy="roll pitch yaw"/>`` is the placement of
the joint frame in its parent link frame: ``xyz`` in metres, ``rpy`` in
radians as fixed-axis angles, ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``.
"""

from __future__ import annotations

import codecs
import html
import math
import re
from collections.abc import Mapping

import numpy as np
import pinocchio
from lxml import etree

from pincal.records import dataclass
from pincal.errors import RobotError

_PARSER = etree.XMLParser(
    remove_blank_text=False,
    remove_comments=False,
    strip_cdata=False,
    resolve_entities=False,
    no_network=True,
)


_BOMS = (
    (codecs.BOM_UTF8, "utf-8"),
    (codecs.BOM_UTF16_LE, "utf-16-le"),
    (codecs.BOM_UTF16_BE, "utf-16-be"),
)


def parse_robot_xml(data: bytes, source: str) -> etree._Element:
    """The ``<robot>`` root of well-formed URDF bytes without an internal DTD subset."""
    try:
        root = etree.fromstring(data, _PARSER)
    except etree.XMLSyntaxError as exc:
        message = " ".join(str(exc).split())
        raise RobotError(f"{source}: malformed XML: {message}") from None
    if root.getroottree().docinfo.internalDTD is not None:
        raise RobotError(
            f"{source}: the document has an internal DTD subset (<!DOCTYPE ... [...]>); pincal refuses it, "
            "since its entities could hide joints: expand or remove it"
        )
    if root.tag != "robot":
        raise RobotError(f"{source}, line {root.sourceline}: the root element is <{root.tag}>, not <robot>")
    return root


def robot_joints(root: etree._Element, source: str) -> dict[str, etree._Element]:
    """The ``<joint>`` children of ``<robot>`` by name, in document order."""
    joints: dict[str, etree._Element] = {}
    for joint in root.iterchildren("joint"):
        name = joint.get("name")
        if name is None:
            raise RobotError(f"{source}: a joint on line {joint.sourceline} has no name")
        if name in joints:
            raise RobotError(f"{source}: joint {name!r} is defined more than once")
        joints[name] = joint
    return joints


def decode_urdf(data: bytes, declared: str | None, source: str) -> tuple[bytes, str, str]:
    """``(byte-order mark, encoding, text)``: the bytes decoded as the XML parser decodes them."""
    for bom, encoding in _BOMS:
        if data.startswith(bom):
            break
    else:
        bom, encoding = b"", declared or "utf-8"
    try:
        return bom, encoding, data[len(bom):].decode(encoding)
    except (LookupError, UnicodeDecodeError) as exc:
        raise RobotError(f"{source}: cannot decode the URDF as {encoding}: {exc}") from None


# One markup token of a well-formed document. Character data never contains
# a raw "<", so scanning for these tokens from the left sees every tag.
TOKEN = re.compile(
    r"""
      <!--.*?-->
    | <!\[CDATA\[.*?\]\]>
    | <\?.*?\?>
    | <!DOCTYPE[^\[>]*(?:\[.*?\])?\s*>
    | </(?P<end>[^\s>]+)\s*>
    | <(?P<start>[^\s/>!?]+)(?:\s+[^\s=/>]+\s*=\s*(?:"[^"]*"|'[^']*'))*\s*(?P<empty>/?)>
    """,
    re.DOTALL | re.VERBOSE,
)


ATTRIBUTE = re.compile(
    r"""(?P<head>\s+(?P<name>[^\s=/>]+)\s*=\s*)(?P<q>["'])(?P<value>.*?)(?P=q)""",
    re.DOTALL,
)


def rotation_to_rpy(rotation: np.ndarray) -> np.ndarray:
    """URDF ``(roll, pitch, yaw)`` in radians with ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    Pitch is in ``[-pi/2, pi/2]``. Near pitch = +-pi/2 roll and yaw are not
    separately defined; the result still reproduces ``rotation`` to rounding.
    """
    r = np.asarray(rotation, dtype=float)
    yaw = math.atan2(r[1, 0], r[0, 0])
    # Undoing the yaw leaves Ry(pitch) Rx(roll), whose entries give pitch and
    # roll through well-conditioned atan2 calls even at gimbal lock.
    c, s = math.cos(yaw), math.sin(yaw)
    m = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) @ r
    pitch = math.atan2(-m[2, 0], m[0, 0])
    roll = math.atan2(-m[1, 2], m[1, 1])
    return np.array([roll, pitch, yaw])


def patch_joint_origins(
    urdf_text: bytes,
    origins: Mapping[str, pinocchio.SE3],
    source: str = "<urdf>",
    note: str | None = None,
    root: etree._Element | None = None,
) -> bytes:
    """Return ``urdf_text`` with each named joint's origin set to the given placement.

    ``origins`` maps joint names to placements parent link frame -> joint
    frame (metres). Only the ``xyz`` and ``rpy`` attributes of the joint's
    first ``<origin>`` change; a joint without one gets a new ``<origin>`` as
    its first child. ``note``, if given, becomes a comment right after the
    ``<robot>`` start tag. Every other byte of the input is kept. ``root``: the ``<robot>``
    element ``urdf_text`` parses to, if the caller has it already.
    """
    root = parse_robot_xml(urdf_text, source) if root is None else root
    joints = robot_joints(root, source)
    for name in origins:
        if name not in joints:
            raise RobotError(f"{source}: joint {name!r} not found in the URDF")
    bom, encoding, text = decode_urdf(urdf_text, root.getroottree().docinfo.encoding, source)
    spans = _locate_joints(text)
    # The text scan must see the same joints as lxml before it is trusted.
    found = [(_attribute(span.start[0], "name"), span.origin is not None) for span in spans]
    if found != [(name, joint.find("origin") is not None) for name, joint in joints.items()]:
        raise RobotError(f"{source}: cannot locate the joints in the file text")
    edits = []
    for span, name in zip(spans, joints):
        if name in origins:
            edits.append(_origin_edit(text, span, _origin_values(origins[name], source, name)))
    if note is not None:
        edits.append(note_edit(text, note))
    for start, end, replacement in sorted(edits, reverse=True):
        text = text[:start] + replacement + text[end:]
    return bom + text.encode(encoding)


def note_edit(text: str, note: str) -> tuple[int, int, str]:
    """``(start, end, replacement)`` that puts ``<!-- note -->`` after the root element's start tag."""
    if "--" in note or note.endswith("-"):
        raise ValueError("an XML comment cannot hold '--' or end with '-'")
    root = next(t for t in TOKEN.finditer(text) if t["start"] is not None)
    following = text[root.end():text.find("<", root.end())]
    indent = re.search(r"\r?\n[ \t]*\Z", following)
    return root.end(), root.end(), f"{indent[0] if indent else ' '}<!-- {note} -->"


@dataclass(eq=False)  # a record of one run: compared by identity
class _JointSpan:
    """Where a ``<joint>`` start tag and its first ``<origin>`` tag are in the text."""

    start: re.Match[str]
    origin: re.Match[str] | None = None


def _locate_joints(text: str) -> list[_JointSpan]:
    """The ``<joint>`` children of the root element, found in the raw text."""
    spans: list[_JointSpan] = []
    current: _JointSpan | None = None
    depth = 0
    for token in TOKEN.finditer(text):
        if token["end"] is not None:
            depth -= 1
            continue
        name = token["start"]
        if name is None:
            continue
        if depth == 1:
            current = _JointSpan(token) if name == "joint" else None
            if current is not None:
                spans.append(current)
        elif depth == 2 and name == "origin" and current is not None and current.origin is None:
            current.origin = token
        if not token["empty"]:
            depth += 1
    return spans


def _origin_values(placement: pinocchio.SE3, source: str, joint: str) -> dict[str, str]:
    xyz = np.asarray(placement.translation, dtype=float)
    rpy = rotation_to_rpy(placement.rotation)
    if not (np.all(np.isfinite(xyz)) and np.all(np.isfinite(rpy))):
        raise RobotError(f"{source}: joint {joint!r} has a non-finite placement")
    return {"xyz": format_numbers(xyz), "rpy": format_numbers(rpy)}


def format_numbers(values: np.ndarray) -> str:
    # repr() is the shortest text that parses back to the same double; -0.0
    # would print as "-0.0", which is noise in a diff.
    return " ".join(repr(float(v) if v != 0 else 0.0) for v in values)


def _origin_edit(text: str, span: _JointSpan, values: dict[str, str]) -> tuple[int, int, str]:
    """``(start, end, replacement)`` that puts ``values`` into the joint's origin."""
    if span.origin is not None:
        return span.origin.start(), span.origin.end(), set_attributes(span.origin[0], values)
    new = "<origin" + "".join(f' {k}="{v}"' for k, v in values.items()) + "/>"
    tag = span.start
    if tag["empty"]:
        opened = re.sub(r"\s*/>\Z", ">", tag[0])
        return tag.start(), tag.end(), f"{opened}{new}</joint>"
    # Reuse the line break and indentation that precede the joint's current
    # first child, so the new origin lines up with its siblings.
    following = text[tag.end():text.find("<", tag.end())]
    indent = re.search(r"\r?\n[ \t]*\Z", following)
    return tag.end(), tag.end(), (indent[0] if indent else "") + new


def _attribute(tag: str, name: str) -> str | None:
    """The value of attribute ``name`` in a start tag's text, references resolved as XML does."""
    for match in ATTRIBUTE.finditer(tag):
        if match["name"] == name:
            return html.unescape(match["value"])
    return None


def set_attributes(tag: str, values: dict[str, str]) -> str:
    """Set attributes of a start tag in place, appending those it lacks."""
    missing = dict(values)

    def replace(match: re.Match[str]) -> str:
        if match["name"] not in missing:
            return match[0]
        return f'{match["head"]}{match["q"]}{missing.pop(match["name"])}{match["q"]}'

    tag = ATTRIBUTE.sub(replace, tag)
    end = re.search(r"\s*/?>\Z", tag).start()
    return tag[:end] + "".join(f' {k}="{v}"' for k, v in missing.items()) + tag[end:]
