r"""How each chain joint's placement is written: Denavit-Hartenberg, Hayati or coaxial, exact at nominal.

Each chain joint ``k`` gets an *axis frame* :math:`\hat A_k` rigidly attached
to its link, with z along the joint axis and origin on it. Joint ``k``'s
placement is described relative to the previous joint's axis frame by
Denavit-Hartenberg parameters, or by Hayati's where the two axes are
(nearly) parallel, so that no nominal value explodes (see
:mod:`pincal.model.parametrisation` for the formulas and the parameter names).
The axis frames come from the nominal chain: DH origins at the feet of the
common normals, Hayati origins where the next axis crosses the plane normal
to the previous one, x along the normal (or a deterministic direction where
the axes meet or coincide).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.model.robot import ChainJoint, Robot
from pincal.transforms import joint_motion, rot_x, rot_y, rot_z, se3

#: Consecutive axes closer to parallel than this [rad] use Hayati's parameters.
PARALLEL_AXES_THRESHOLD = 0.2
#: Parallel axes closer than this [m] use the coaxial (Cartesian) form.
COAXIAL_DISTANCE = 1e-3
_COINCIDENT = 1e-9  # [m] below this, the axes meet and the normal is defined by the cross product


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
class JointLink:
    """The placement of one chain joint relative to the previous joint axis.

    Attributes:
        joint: The chain joint.
        form: ``"root"`` (first joint, placement fixed), ``"dh"``, ``"hayati"``, or
            ``"coaxial"`` (parallel axes within 1 mm of each other: Hayati with the
            offset between the axes in Cartesian ``a``, ``b`` rather than polar form,
            which is singular when the axes meet).
        kinds: The geometric parameter kinds, in vector order (``offset`` last).
        nominal_values: Nominal value of each kind.
        previous_axis_frame: Axis frame of the previous joint, in that joint's frame.
        axis_frame: This joint's axis frame, in this joint's frame.
        gamma: Constant rotation about this joint's axis in the link transform [rad].
        nominal_placement: Pinocchio joint placement at nominal (parent joint -> joint).
    """

    joint: ChainJoint
    form: str
    kinds: tuple[str, ...]
    nominal_values: np.ndarray
    previous_axis_frame: pin.SE3 | None
    axis_frame: pin.SE3
    gamma: float
    nominal_placement: pin.SE3

    def placement(self, values: np.ndarray) -> pin.SE3:
        """The joint placement (previous joint frame -> this joint frame) for ``values``."""
        p = dict(zip(self.kinds, values))
        motion = joint_motion(self.joint.axis, p["offset"], self.joint.prismatic)
        if self.form == "root":
            return self.nominal_placement * motion
        return self.previous_axis_frame * self.link_transform(p) * self.axis_frame.inverse() * motion

    def link_transform(self, p: dict[str, float]) -> pin.SE3:
        """Previous axis frame -> this axis frame (joint offset excluded)."""
        rotation = rot_z(p.get("theta", 0.0))
        if self.form == "dh":
            translation = rotation @ np.array([p["a"], 0.0, p["d"]])
            rotation = rotation @ rot_x(p["alpha"])
        else:
            translation = rotation @ np.array([p["a"], p.get("b", 0.0), 0.0])
            rotation = rotation @ rot_x(p["alpha"]) @ rot_y(p["beta"])
        return se3(rotation @ rot_z(self.gamma), translation)


def joint_links(robot: Robot) -> list[JointLink]:
    """Every chain joint's link form, parameter kinds and nominal values, in chain order (exact at nominal)."""
    model = robot.chain_model
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    frames = [data.oMi[j.index] for j in robot.chain]
    axes = [f.rotation @ j.axis for f, j in zip(frames, robot.chain)]
    origins, x_axes, forms = [frames[0].translation.copy()], [], ["root"]
    for k in range(1, len(frames)):
        parallel = _angle(axes[k - 1], axes[k]) < PARALLEL_AXES_THRESHOLD
        forms.append("hayati" if parallel else "dh")
        locate = _hayati_origin if parallel else _dh_origin
        origin, x_prev = locate(origins[k - 1], axes[k - 1], frames[k].translation, axes[k])
        if parallel and np.linalg.norm(origin - origins[k - 1]) < COAXIAL_DISTANCE:
            forms[-1] = "coaxial"
        origins.append(origin)
        x_axes.append(x_prev if x_prev is not None else _default_x(frames[k - 1], axes[k - 1]))
    x_axes.append(_default_x(frames[-1], axes[-1]))
    axis_frames = [se3(np.column_stack([x, np.cross(z, x), z]), o) for x, z, o in zip(x_axes, axes, origins)]
    links = []
    for k, joint in enumerate(robot.chain):
        local = frames[k].inverse() * axis_frames[k]
        placement = model.jointPlacements[joint.index].copy()
        if k == 0:
            links.append(JointLink(joint, "root", ("offset",), np.zeros(1), None, local, 0.0, placement))
            continue
        previous = frames[k - 1].inverse() * axis_frames[k - 1]
        kinds, values, gamma = _decompose(forms[k], axis_frames[k - 1].inverse() * axis_frames[k])
        if robot.chain[k - 1].prismatic:
            kinds, values = ("theta", *kinds), np.concatenate([[0.0], values])
        links.append(
            JointLink(joint, forms[k], (*kinds, "offset"), np.append(values, 0.0), previous, local, gamma, placement)
        )
    return links


def _angle(u: np.ndarray, v: np.ndarray) -> float:
    """Angle between two lines' directions, in [0, pi/2] (anti-parallel counts as parallel)."""
    return float(np.arctan2(np.linalg.norm(np.cross(u, v)), abs(u @ v)))


def _dh_origin(o_prev, z_prev, o_next, z_next):
    """Foot of the common normal on the next axis, and the normal's direction (from the previous axis).

    The direction is the cross product of the axes (exact even when the
    axes nearly meet), pointed from the previous axis to the next.
    """
    w = o_prev - o_next
    b = z_prev @ z_next
    s = (b * (z_next @ w) - z_prev @ w) / (1.0 - b * b)
    t = (z_next @ w - b * (z_prev @ w)) / (1.0 - b * b)
    foot_prev, foot_next = o_prev + s * z_prev, o_next + t * z_next
    normal = np.cross(z_prev, z_next)
    normal /= np.linalg.norm(normal)
    return foot_next, (normal if (foot_next - foot_prev) @ normal >= 0.0 else -normal)


def _hayati_origin(o_prev, z_prev, o_next, z_next):
    """Where the next axis crosses the plane through the previous origin normal to the previous axis."""
    t = -((o_next - o_prev) @ z_prev) / (z_next @ z_prev)
    origin = o_next + t * z_next
    radial = origin - o_prev
    length = np.linalg.norm(radial)
    return origin, (radial / length if length > _COINCIDENT else None)


def _default_x(frame: pin.SE3, z: np.ndarray) -> np.ndarray:
    """A deterministic unit vector normal to ``z``, from the joint frame's own axes."""
    for candidate in frame.rotation.T:
        x = candidate - (candidate @ z) * z
        if np.linalg.norm(x) > 0.5:
            return x / np.linalg.norm(x)
    raise AssertionError("an orthonormal frame always has an axis far from z")


def _decompose(form: str, transform: pin.SE3) -> tuple[tuple[str, ...], np.ndarray, float]:
    """DH (d, a, alpha) or Hayati (a, alpha, beta) values and gamma of an axis-to-axis transform."""
    r, t = transform.rotation, transform.translation
    alpha = np.arctan2(-r[1, 2], r[2, 2])
    gamma = float(np.arctan2(-r[0, 1], r[0, 0]))
    if form == "dh":
        return ("d", "a", "alpha"), np.array([t[2], t[0], alpha]), gamma
    beta = np.arctan2(r[0, 2], np.hypot(r[1, 2], r[2, 2]))
    if form == "coaxial":
        return ("a", "b", "alpha", "beta"), np.array([t[0], t[1], alpha, beta]), gamma
    return ("a", "alpha", "beta"), np.array([t[0], alpha, beta]), gamma


__all__ = ["COAXIAL_DISTANCE", "JointLink", "PARALLEL_AXES_THRESHOLD", "joint_links"]
