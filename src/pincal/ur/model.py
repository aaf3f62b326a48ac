"""Universal Robots arms as their calibrations describe them: segments, models, DH values, angle conventions.

Frames, in ur_description's layout (tf_prefix ""), metres and radians:

- ``base_link`` is REP-103 aligned (x forward); ``base_link_inertia`` and
  ``base`` are both ``Rz(pi)`` from it and are the controller's *Base* frame,
  which is also frame 0 of UR's DH chain.
- Segment ``k`` (``shoulder``, ``upper_arm``, ``forearm``, ``wrist_1``,
  ``wrist_2``, ``wrist_3``) is the placement of joint ``k``'s frame in the
  child link frame of joint ``k - 1`` (``base_link_inertia`` for the
  shoulder): the ``<origin>`` of joint :data:`JOINTS` ``[k]``. Every joint
  turns about its frame's z axis.
- ``wrist_3_link`` coincides with ``tool0`` (the fixed flange and tool0
  rotations cancel) and with frame 6 of UR's DH chain: the flange.

Angles. ur_calibration writes each segment's ``roll, pitch, yaw`` from Eigen
``eulerAngles(0, 1, 2)``: ``R = Rx(roll) Ry(pitch) Rz(yaw)`` ("as_written").
ur_description reads the same three numbers as URDF rpy:
``R = Rz(yaw) Ry(pitch) Rx(roll)`` ("urdf"). The two differ by micrometres
to tens of micrometres at the flange for real calibrations; pincal keeps
rotation matrices and converts angles only at the file boundary
(:mod:`pincal.ur.files`).
"""

from __future__ import annotations

import math

import pinocchio as pin

from pincal.records import dataclass
from pincal.transforms import rot_x, rot_y, rot_z

UR_MODELS = ("ur3", "ur3e", "ur5", "ur5e", "ur10", "ur10e", "ur16e")
SEGMENTS = ("shoulder", "upper_arm", "forearm", "wrist_1", "wrist_2", "wrist_3")
#: ur_calibration segment -> the ur_description joint whose <origin> it is.
JOINTS = {
    "shoulder": "shoulder_pan_joint",
    "upper_arm": "shoulder_lift_joint",
    "forearm": "elbow_joint",
    "wrist_1": "wrist_1_joint",
    "wrist_2": "wrist_2_joint",
    "wrist_3": "wrist_3_joint",
}
#: Optional segment "flange" (DH frame 6 in wrist_3_link, only from calibration.conf with a6 or alpha6
#: non-zero) is applied to this fixed joint: origin = flange * the nominal rpy (0, -pi/2, -pi/2).
FLANGE_JOINT = "wrist_3-flange"
#: A segment's keys in a kinematics YAML, in ur_calibration's order.
SEGMENT_KEYS = ("x", "y", "z", "roll", "pitch", "yaw")

#: UR's published DH parameters: d [m] and a [m] of joints 1..6 (theta offsets are 0).
UR_DH = {
    "ur3": ((0.1519, 0.0, 0.0, 0.11235, 0.08535, 0.0819), (0.0, -0.24365, -0.21325, 0.0, 0.0, 0.0)),
    "ur3e": ((0.15185, 0.0, 0.0, 0.13105, 0.08535, 0.0921), (0.0, -0.24355, -0.2132, 0.0, 0.0, 0.0)),
    "ur5": ((0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823), (0.0, -0.425, -0.39225, 0.0, 0.0, 0.0)),
    "ur5e": ((0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996), (0.0, -0.425, -0.3922, 0.0, 0.0, 0.0)),
    "ur10": ((0.1273, 0.0, 0.0, 0.163941, 0.1157, 0.0922), (0.0, -0.612, -0.5723, 0.0, 0.0, 0.0)),
    "ur10e": ((0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655), (0.0, -0.6127, -0.57155, 0.0, 0.0, 0.0)),
    "ur16e": ((0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655), (0.0, -0.4784, -0.36, 0.0, 0.0, 0.0)),
}
#: DH alpha [rad] of joints 1..6, the same for every model.
UR_DH_ALPHA = (math.pi / 2.0, 0.0, 0.0, math.pi / 2.0, -math.pi / 2.0, 0.0)
#: The [mounting] deltas of a calibration.conf, six values each (joints 1..6).
DH_DELTAS = ("delta_theta", "delta_a", "delta_d", "delta_alpha")


@dataclass(frozen=True)
class URKinematics:
    """A UR arm's calibrated geometry in ur_description's segment layout.

    Attributes:
        segments: Segment name (:data:`SEGMENTS`, optionally ``"flange"``) ->
            placement, as truly meant: the joint frame in its parent link frame [m].
        hash: The calibration's ``hash`` entry, if any.
    """

    segments: dict[str, pin.SE3]
    hash: str | None = None


#: How a segment's roll, pitch, yaw make its rotation: as ur_calibration writes them, or as URDF rpy.
ANGLE_CONVENTIONS = {
    "as_written": lambda roll, pitch, yaw: rot_x(roll) @ rot_y(pitch) @ rot_z(yaw),
    "urdf": lambda roll, pitch, yaw: rot_z(yaw) @ rot_y(pitch) @ rot_x(roll),
}


__all__ = ["ANGLE_CONVENTIONS", "DH_DELTAS", "FLANGE_JOINT", "JOINTS", "SEGMENTS", "SEGMENT_KEYS", "UR_DH", "UR_DH_ALPHA",
           "UR_MODELS", "URKinematics"]
