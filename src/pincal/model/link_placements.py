"""Every chain joint's placement at once, in numpy: the inner loop of every chain evaluation.

:meth:`pincal.model.joint_links.JointLink.placement` composes one joint's
placement from its elementary rotations; a fit evaluates the chain a few
hundred times, and composing Pinocchio placements joint by joint costs more
than the chain kinematics they feed. Here the same product,

.. math::

    M_k = P_k \\, L_k(\\theta, a, b, d, \\alpha, \\beta) \\, R_z(\\gamma_k) \\hat A_k^{-1} \\, J_k(\\text{offset}),

is evaluated for all joints in a few array operations: ``P_k`` (the previous
axis frame) and ``R_z(gamma) A^-1`` are constants, ``L_k`` is written out
(``R_z(theta) R_x(alpha) R_y(beta)`` and ``R_z(theta) [a, b, d]``; a DH link
has ``b = beta = 0``, a Hayati one ``d = 0``) and ``J_k`` is Rodrigues'
rotation about the joint axis (or a translation along it). The root joint
has ``P = `` its nominal placement and ``L = R_z(gamma) A^-1 = I``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.model.joint_links import JointLink
from pincal.transforms import rot_z, se3

_LINK_KINDS = ("theta", "alpha", "beta", "a", "b", "d")  # angles first: their sines and cosines are one call each


@dataclass(frozen=True, eq=False, repr=False)  # arrays: neither compared nor printed
class LinkPlacements:
    """The constants of the chain's placements, and their evaluation at a parameter vector.

    Attributes:
        value_index: (6, n) where theta, alpha, beta, a, b and d of each joint are in phi
            (-1: not a parameter of that joint's form, zero).
        offset_index: (n,) where each joint's encoder offset is in phi.
        left: (n, 3, 3) and (n, 3): each joint's previous axis frame (the root's: its nominal placement).
        right: (n, 3, 3) and (n, 3): ``Rz(gamma) * axis_frame^-1`` (the root's: identity).
        cross, cross2: (n, 3, 3) the cross-product matrices of the joint axes (in their own frames), and
            those squared.
        prismatic: (n,) 1 for a prismatic joint, else 0; ``revolute`` the other way round.
        right_axes: (n, 3) ``Rz(gamma) * axis_frame^-1`` applied to each joint axis (the direction of a slide).
        identity: (n, 3, 3) identity rotations.
    """

    value_index: np.ndarray
    offset_index: np.ndarray
    left: tuple[np.ndarray, np.ndarray]
    right: tuple[np.ndarray, np.ndarray]
    cross: np.ndarray
    cross2: np.ndarray
    prismatic: np.ndarray
    revolute: np.ndarray
    right_axes: np.ndarray
    identity: np.ndarray

    @classmethod
    def of(cls, links: Sequence[JointLink], joint_slices: Sequence[slice]) -> LinkPlacements:
        """The constants of ``links``, whose values lie at ``joint_slices`` of phi."""
        value_index = np.array([[block.start + link.kinds.index(k) if k in link.kinds else -1 for k in _LINK_KINDS]
                                for link, block in zip(links, joint_slices)], dtype=int).T
        left = [link.nominal_placement if link.form == "root" else link.previous_axis_frame for link in links]
        right = [pin.SE3.Identity() if link.form == "root" else se3(rot_z(link.gamma)) * link.axis_frame.inverse()
                 for link in links]
        axes = np.array([link.joint.axis for link in links], dtype=float)
        cross = np.zeros((len(links), 3, 3))
        cross[:, 0, 1], cross[:, 0, 2], cross[:, 1, 2] = -axes[:, 2], axes[:, 1], -axes[:, 0]
        cross -= cross.transpose(0, 2, 1)
        prismatic = np.array([float(link.joint.prismatic) for link in links])
        right_rotation = np.array([m.rotation for m in right])
        return cls(
            value_index, np.array([block.stop - 1 for block in joint_slices], dtype=int),
            (np.array([m.rotation for m in left]), np.array([m.translation for m in left])),
            (right_rotation, np.array([m.translation for m in right])), cross, cross @ cross, prismatic,
            1.0 - prismatic, _apply(right_rotation, axes), np.broadcast_to(np.eye(3), (len(links), 3, 3)),
        )

    def evaluate(self, phi: np.ndarray, fold_offsets: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(n, 3, 3) rotations and (n, 3) translations [m] of the joint placements at ``phi``.

        With ``fold_offsets=False`` the encoder offsets are left out.
        """
        values = np.append(phi, 0.0)[self.value_index]  # index -1: the zero appended
        (ct, ca, cb), (st, sa, sb) = np.cos(values[:3]), np.sin(values[:3])
        a, b, d = values[3:]
        link = np.empty((len(ct), 3, 3))  # Rz(theta) Rx(alpha) Ry(beta)
        st_sa, ct_sa = st * sa, ct * sa
        link[:, 0, 0], link[:, 0, 1], link[:, 0, 2] = cb * ct - sb * st_sa, -st * ca, sb * ct + cb * st_sa
        link[:, 1, 0], link[:, 1, 1], link[:, 1, 2] = cb * st + sb * ct_sa, ct * ca, sb * st - cb * ct_sa
        link[:, 2, 0], link[:, 2, 1], link[:, 2, 2] = -sb * ca, sa, cb * ca
        link_translation = np.empty((len(ct), 3))
        link_translation[:, 0], link_translation[:, 1], link_translation[:, 2] = ct * a - st * b, st * a + ct * b, d
        offset = phi[self.offset_index] * fold_offsets
        angle = offset * self.revolute
        motion = self.identity + np.sin(angle)[:, None, None] * self.cross + (1.0 - np.cos(angle))[:, None, None] * self.cross2
        (left, left_t), (right, right_t) = self.left, self.right
        outer = left @ link
        rotations = outer @ (right @ motion)
        inner_t = (offset * self.prismatic)[:, None] * self.right_axes + right_t  # right @ (axis * slide) + right_t
        translations = _apply(outer, inner_t) + _apply(left, link_translation) + left_t
        return rotations, translations


def _apply(rotations: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """(n, 3) each rotation (n, 3, 3) applied to its vector (n, 3)."""
    return np.einsum("nij,nj->ni", rotations, vectors)


__all__ = ["LinkPlacements"]
