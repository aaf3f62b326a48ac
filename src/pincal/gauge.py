"""Holding fixed what the data cannot see: the overall scale of plane-contact calibrations, the arm's turn.

Plane contacts carry no length: scaling the arm, the tool and the planes
together moves no contact off its plane, and the cost even falls to zero
with the arm shrunk to a point. The scale is then held at the nominal
model's, as the norm of the joint lengths: steps have no component along the
scale direction, and every accepted point is rescaled back onto that norm.
Pincal reports that the scale was not identified.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pincal.parametrisation import Parametrisation


@dataclass(frozen=True)
class ScaleGauge:
    """The overall scale, held at ``reference`` (norm of the joint lengths [m]).

    Attributes:
        param: The parametrisation.
        candidates: (P,) parameters the solve may move.
        reference: Norm of the joint lengths to keep.
    """

    param: Parametrisation
    candidates: np.ndarray
    reference: float

    @classmethod
    def at(cls, param: Parametrisation, candidates: np.ndarray, phi: np.ndarray) -> "ScaleGauge":
        return cls(param, candidates, float(np.linalg.norm(phi[param.length_mask()])))

    def direction(self, phi: np.ndarray) -> np.ndarray:
        """(P,) the scale direction at ``phi``, restricted to the candidates."""
        return self.param.scale_direction(phi) * self.candidates

    def fix(self, phi: np.ndarray) -> np.ndarray:
        """``phi`` rescaled so that its joint lengths have the reference norm."""
        norm = float(np.linalg.norm(phi[self.param.length_mask()]))
        return self.param.scaled(phi, self.reference / norm) if norm > 0 else phi


def first_axis_turn(param: Parametrisation, candidates: np.ndarray) -> np.ndarray | None:
    """(P,) the arm turned about its first fixed axis and every session's frame turned back, or None.

    The first revolute joint whose axis line no earlier joint moves (earlier
    joints may only slide along it, as a torso lift under a turning arm):
    its offset and the bases together. No measurement sees this (it is why
    the first joint's offset merges with the base), but fixed points'
    residuals, vectors in the root frame, turn with it. None without such a
    joint, or when the stage does not free all of the direction's parameters.
    """
    from pincal.sessions import base_blocks

    placement, slides = pin.SE3.Identity(), []
    for k, link in enumerate(param.links):
        placement = placement * link.nominal_placement
        axis = placement.rotation @ link.joint.axis
        if link.joint.prismatic:
            slides.append(axis)
            continue
        if any(np.linalg.norm(np.cross(axis, slide)) > 1e-9 for slide in slides):
            return None
        twist = np.concatenate([np.cross(placement.translation, axis), axis])
        out = np.zeros(param.size)
        out[param.joint_slices[k].stop - 1] = 1.0  # the joint's offset
        for _, indices in base_blocks(param):
            out[indices] = -twist  # B exp(-twist): the frame turned back about the same line
        return out if np.all(candidates[out != 0]) else None
    return None
