"""Write calibrated joint origins back into the user's own URDF file.

A joint's ``<origin xyz="x y z" rpy="roll pitch yaw"/>`` is the placement of
the joint frame in its parent link frame: ``xyz`` in metres, ``rpy`` in
radians as fixed-axis angles, ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``.

The file is edited, not regenerated. lxml checks that the file is well formed
and tells which joints exist, but re-serialising an lxml tree is not lossless
(it moves ``xmlns`` declarations before other attributes, rewrites ``" />"``
as ``"/>"``, drops the line breaks between top-level comments and rewrites
the XML declaration). So the new attribute values are spliced into the
original text, and every byte outside the patched ``<origin>`` tags is kept.
Documents with an internal DTD subset are refused (see
:mod:`pincal.io.urdf_document`), and the edited text is parsed back and
checked to hold exactly the intended origins before it is returned.
"""

from __future__ import annotations

import html
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio

from pincal.errors import OutputError, RobotError
from pincal.io.files import same_file, write_atomically
from pincal.io.urdf_document import UrdfDocument, decode_urdf, parse_robot_xml, robot_joints

__all__ = [
    "corrected_urdf_bytes",
    "patch_joint_origins",
    "read_joint_origins",
    "rotation_to_rpy",
    "write_corrected_urdf",
    "write_patched_urdf",
]

# One markup token of a well-formed document. Character data never contains
# a raw "<", so scanning for these tokens from the left sees every tag.
_TOKEN = re.compile(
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
_ATTRIBUTE = re.compile(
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


def read_joint_origins(urdf_path: str | Path) -> dict[str, pinocchio.SE3]:
    """Each joint's ``<origin>`` as an SE3, parent link frame -> joint frame.

    A missing ``<origin>`` or a missing ``xyz``/``rpy`` attribute is zero.
    Only joints that are direct children of ``<robot>`` are read.
    """
    return dict(UrdfDocument.read(urdf_path).joint_origins)


def patch_joint_origins(
    urdf_text: bytes,
    origins: Mapping[str, pinocchio.SE3],
    source: str = "<urdf>",
    note: str | None = None,
) -> bytes:
    """Return ``urdf_text`` with each named joint's origin set to the given placement.

    ``origins`` maps joint names to placements parent link frame -> joint
    frame (metres). Only the ``xyz`` and ``rpy`` attributes of the joint's
    first ``<origin>`` change; a joint without one gets a new ``<origin>`` as
    its first child. ``note``, if given, becomes a comment right after the
    ``<robot>`` start tag. Every other byte of the input is kept.
    """
    root = parse_robot_xml(urdf_text, source)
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
        edits.append(_note_edit(text, note))
    for start, end, replacement in sorted(edits, reverse=True):
        text = text[:start] + replacement + text[end:]
    return bom + text.encode(encoding)


def _note_edit(text: str, note: str) -> tuple[int, int, str]:
    """``(start, end, replacement)`` that puts ``<!-- note -->`` after the root element's start tag."""
    if "--" in note or note.endswith("-"):
        raise ValueError("an XML comment cannot hold '--' or end with '-'")
    root = next(t for t in _TOKEN.finditer(text) if t["start"] is not None)
    following = text[root.end():text.find("<", root.end())]
    indent = re.search(r"\r?\n[ \t]*\Z", following)
    return root.end(), root.end(), f"{indent[0] if indent else ' '}<!-- {note} -->"


def write_corrected_urdf(
    source_path: str | Path,
    out_path: str | Path,
    origins: Mapping[str, pinocchio.SE3],
) -> None:
    """Write a copy of ``source_path`` with the given joint origins to ``out_path``.

    The output appears atomically: it is written to a temporary file in the
    same directory and renamed, so a failure never leaves a partial file. The
    source is never modified; asking to overwrite it raises ``OutputError``.
    """
    write_patched_urdf(UrdfDocument.read(source_path), out_path, origins)


def write_patched_urdf(document: UrdfDocument, out_path: str | Path, origins: Mapping[str, pinocchio.SE3]) -> None:
    """Write ``document`` (as read, not read again) with the given joint origins to ``out_path``, atomically."""
    if same_file(document.source, out_path):
        raise OutputError(f"{out_path}: refusing to overwrite the source URDF {document.source}")
    write_atomically(out_path, document.patched(origins))


def corrected_urdf_bytes(
    source_path: str | Path, origins: Mapping[str, pinocchio.SE3], note: str | None = None
) -> bytes:
    """The bytes of ``source_path`` with the given joint origins and note (see :meth:`UrdfDocument.patched`)."""
    return UrdfDocument.read(source_path).patched(origins, note)


@dataclass
class _JointSpan:
    """Where a ``<joint>`` start tag and its first ``<origin>`` tag are in the text."""

    start: re.Match[str]
    origin: re.Match[str] | None = None


def _locate_joints(text: str) -> list[_JointSpan]:
    """The ``<joint>`` children of the root element, found in the raw text."""
    spans: list[_JointSpan] = []
    current: _JointSpan | None = None
    depth = 0
    for token in _TOKEN.finditer(text):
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
    return {"xyz": _numbers(xyz), "rpy": _numbers(rpy)}


def _numbers(values: np.ndarray) -> str:
    # repr() is the shortest text that parses back to the same double; -0.0
    # would print as "-0.0", which is noise in a diff.
    return " ".join(repr(float(v) if v != 0 else 0.0) for v in values)


def _origin_edit(text: str, span: _JointSpan, values: dict[str, str]) -> tuple[int, int, str]:
    """``(start, end, replacement)`` that puts ``values`` into the joint's origin."""
    if span.origin is not None:
        return span.origin.start(), span.origin.end(), _set_attributes(span.origin[0], values)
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
    for match in _ATTRIBUTE.finditer(tag):
        if match["name"] == name:
            return html.unescape(match["value"])
    return None


def _set_attributes(tag: str, values: dict[str, str]) -> str:
    """Set attributes of a start tag in place, appending those it lacks."""
    missing = dict(values)

    def replace(match: re.Match[str]) -> str:
        if match["name"] not in missing:
            return match[0]
        return f'{match["head"]}{match["q"]}{missing.pop(match["name"])}{match["q"]}'

    tag = _ATTRIBUTE.sub(replace, tag)
    end = re.search(r"\s*/?>\Z", tag).start()
    return tag[:end] + "".join(f' {k}="{v}"' for k, v in missing.items()) + tag[end:]
