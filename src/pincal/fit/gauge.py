"""Holding fixed what the data cannot see: the overall scale of plane-contact calibrations, the arm's turn.

Plane contacts carry no length: scaling the arm, the tool and the planes
together moves no contact off its plane, and the cost even falls to zero
with the arm shrunk to a point. The scale is then held at the nominal
model's, as the norm of the joint lengths: steps have no component along the
scale direction, and every accepted point is rescaled back onto that norm.
Pincal reports that the scale was not identified.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pincal.records import dataclass
from pincal.model.parametrisation import Parametrisation
from pincal.model.scale import scale_direction, scaled


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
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
        return scale_direction(self.param, phi) * self.candidates

    def fix(self, phi: np.ndarray) -> np.ndarray:
        """``phi`` rescaled so that its joint lengths have the reference norm."""
        norm = float(np.linalg.norm(phi[self.param.length_mask()]))
        return scaled(self.param, phi, self.reference / norm) if norm > 0 else phi


def first_axis_turn(param: Parametrisation, candidates: np.ndarray) -> np.ndarray | None:
    """(P,) the arm turned about its first fixed axis and every session's frame turned back, or None.

    The first joint's offset when it turns (its axis is fixed in the URDF
    root); after a first joint that slides, the next link's ``theta`` (a turn
    about the slide's own axis line, which the slide leaves in place). With
    the bases turned back about the same line, no measurement sees it at any
    parameter values (it is why the first joint's offset merges with the
    base), but fixed points' residuals, vectors in the root frame, turn with
    it. None when the stage does not free all of the direction's parameters.
    """
    from pincal.fit.sessions import base_blocks

    first = param.links[0]
    if not first.joint.prismatic:
        axis = first.nominal_placement.rotation @ first.joint.axis
        centre, index = first.nominal_placement.translation, param.joint_slices[0].stop - 1  # the offset
    elif len(param.links) > 1 and "theta" in param.links[1].kinds:
        line = first.nominal_placement * param.links[1].previous_axis_frame  # the slide's axis frame, in the root
        axis, centre = line.rotation[:, 2], line.translation
        index = param.joint_slices[1].start + param.links[1].kinds.index("theta")
    else:
        return None
    twist = np.concatenate([np.cross(centre, axis), axis])
    out = np.zeros(param.size)
    out[index] = 1.0
    for _, indices in base_blocks(param):
        out[indices] = -twist  # B exp(-twist): the frame turned back about the same line
    return out if np.all(candidates[out != 0]) else None


def step_basis(directions: Sequence[np.ndarray], free: np.ndarray) -> np.ndarray:
    """(F, F - k) orthonormal basis of the free parameters' steps with no part along any held direction.

    ``directions`` are (P,) gauge directions (the overall scale when the data
    cannot see it); ``free`` the (P,) mask of free parameters. The solver
    takes only such steps, so the covariance and every held-out refit live
    in this subspace too: inverting along a gauge direction would give its
    round-off, not a property of the data.
    """
    n = int(np.sum(free))
    held = [d[free] for d in directions if np.linalg.norm(d[free]) > 0]
    if not held:
        return np.eye(n)
    q, _ = np.linalg.qr(np.column_stack([*held, np.eye(n)]))
    return q[:, len(held) : n]
