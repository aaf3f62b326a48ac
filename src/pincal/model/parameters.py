"""The parameters' names, units and blocks: how the vector is laid out, in order.

Joint blocks in chain order (each link's kinds, :mod:`pincal.model.joint_links`),
the base (6), the marker points (3 each), the measured frames (6 each), the
planes (3 each), the fixed points (3 each) and a camera's intrinsics when
they are estimated (``camera.fx`` ... ``camera.k3``: 9, or 12 for the
rational model; :mod:`pincal.measurements.camera`); joint error weights, when
given, are appended by :meth:`pincal.model.parametrisation.Parametrisation.with_joint_errors`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import field

from pincal.records import dataclass
from pincal.model.joint_links import JointLink

_POSE = ("x", "y", "z", "rx", "ry", "rz")


@dataclass(frozen=True)
class Parameter:
    """One named scalar parameter.

    Attributes:
        name: Exact, stable name (``"elbow_joint.a"``, ``"base.rz"``, ``"marker1.x"``).
        unit: ``"m"`` or ``"rad"`` (joint errors: the weight's unit, e.g. ``"rad/(N m)"``; intrinsics:
            ``"px"`` for focal lengths and principal point, ``"1"`` for distortion coefficients).
        block: ``"joint"``, ``"base"``, ``"tool"``, ``"plane"``, ``"point"``, ``"camera"`` (intrinsics)
            or ``"error"`` (joint errors).
        kind: ``offset``, ``theta``, ``d``, ``a``, ``alpha``, ``beta``, ``x``..``rz``,
            or a joint error's kind (``harmonic.sin1``, ``compliance``).
        joint: The chain joint's name for joint and joint error parameters, else None.
        session: The session that owns the parameter (several sessions only), else None.
    """

    name: str
    unit: str
    block: str
    kind: str
    joint: str | None = None
    session: str | None = None


@dataclass(frozen=True)
class BlockLayout:
    """The parameters in vector order and where each block sits."""

    parameters: tuple[Parameter, ...]
    joint_slices: tuple[slice, ...]
    base_slice: slice
    tool_slice: slice
    frame_slice: slice
    plane_slice: slice
    point_slice: slice
    camera_slice: slice = field(default_factory=lambda: slice(0, 0))


def block_layout(
    links: Sequence[JointLink], n_markers: int, n_frames: int, planes: Sequence[str], points: Sequence[str],
    intrinsics: Sequence[str] = (),
) -> BlockLayout:
    """Every parameter's name, unit and block, in vector order (see the module docstring)."""
    parameters: list[Parameter] = []

    def block(names_units_kinds, kind_of_block: str, joint: str | None = None) -> slice:
        start = len(parameters)
        parameters.extend(Parameter(name, unit, kind_of_block, kind, joint) for name, unit, kind in names_units_kinds)
        return slice(start, len(parameters))

    joint_slices = [
        block([(f"{link.joint.name}.{kind}", _joint_unit(link, kind), kind) for kind in link.kinds], "joint", link.joint.name)
        for link in links
    ]
    base = block([(f"base.{k}", _unit(k), k) for k in _POSE], "base")
    tool = block([(f"marker{m}.{k}", "m", k) for m in range(1, n_markers + 1) for k in "xyz"], "tool")
    frames = block([(f"{'tool' if f == 0 else f'tool{f + 1}'}.{k}", _unit(k), k) for f in range(n_frames) for k in _POSE],
                   "tool")
    plane = block([(f"plane.{p}.{k}", "m" if k == "c" else "rad", k) for p in planes for k in "abc"], "plane")
    point = block([(f"point.{p}.{k}", "m", k) for p in points for k in "xyz"], "point")
    camera = block([(f"camera.{k}", "px" if k in ("fx", "fy", "cx", "cy") else "1", k) for k in intrinsics], "camera")
    return BlockLayout(tuple(parameters), tuple(joint_slices), base, tool, frames, plane, point, camera)


def _unit(kind: str) -> str:
    return "m" if kind in "xyz" else "rad"


def _joint_unit(link: JointLink, kind: str) -> str:
    """An encoder offset is in the joint's unit (rad, or m for a slide); d, a and b are lengths."""
    return link.joint.unit if kind == "offset" else ("m" if kind in ("d", "a", "b") else "rad")
