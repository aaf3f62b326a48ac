"""How each joint and base parameter moves the tool: the analytic Jacobian's columns.

Every joint parameter (``theta``, ``d``, ``a``, ``b``, ``alpha``, ``beta``,
``offset``) is a turn about, or a slide along, a line fixed in the frame of
the joint before it, and every base parameter one fixed in the URDF root.
Its twist is therefore constant in that frame: it is computed once per
iteration for all joints together, and one matrix product with the frame's
axes (from the chain state) carries it to every row. A point's velocity
under a twist is ``v + w x (x - pivot)``.
"""

from __future__ import annotations

import weakref

import numpy as np

from pincal.records import dataclass
from pincal.model.kinematics import ChainState, rotate
from pincal.model.parametrisation import Parametrisation

#: Below this many points x rows, the point velocities of every parameter group are formed at once.
_FEW_POINTS = 4096

#: Directions of a link, in the previous joint's frame: the previous axis, the
#: common normal, its normal in the plane, Hayati's beta axis, and this joint's axis.
_Z0, _X1, _Y1, _Y2, _ZK = range(5)
#: Points of a link: the previous axis frame origin, and this axis frame origin.
_O0, _OK = range(2)
#: Each kind's (direction, point or None for a slide).
_KIND_TWIST = {
    "theta": (_Z0, _O0), "d": (_Z0, None), "a": (_X1, None), "b": (_Y1, None),
    "alpha": (_X1, _OK), "beta": (_Y2, _OK),
}
#: The link values the twists depend on, in the layout's column order.
_LINK_VALUES = ("theta", "alpha", "beta", "a", "b", "d")


@dataclass(frozen=True, eq=False, repr=False)  # arrays: neither compared nor printed
class ParameterTwists:
    """The twists of the first ``Q`` parameters (the joint blocks, then the base block) at N rows.

    Per unit of parameter ``i`` ([m] or [rad]) in the group ``(block, k)``, a
    point ``x`` distal to it moves at ``linear[i] + angular[i] x (x - pivots[k])``,
    in the chain state's frame.

    Attributes:
        linear: (Q, 3, N) velocity of the pivot point.
        angular: (Q, 3, N) angular velocity.
        pivots: (n, 3, N) reference points: the origin of the frame that each
            joint's parameters are fixed in (the URDF root's for the first joint and the base).
        groups: The parameter blocks (slices) and the pivot of each.
        pivot_of: (Q,) the pivot of each parameter (the groups cover them all).
    """

    linear: np.ndarray
    angular: np.ndarray
    pivots: np.ndarray
    groups: tuple[tuple[slice, int], ...]
    pivot_of: np.ndarray

    def point_velocities(self, points: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """(Q, N, K, 3) velocity of each of the (K, 3, N) points, per parameter (row order of a Jacobian)."""
        if out is None:
            out = np.empty((self.linear.shape[0], points.shape[2], points.shape[0], 3))
        if points.shape[0] * points.shape[2] <= _FEW_POINTS:  # few rows: every group at once (fewer, larger operations)
            self._fill(out, slice(None), points[None] - self.pivots[self.pivot_of][:, None])
            return out
        for block, k in self.groups:  # group by group: the operands stay in cache
            self._fill(out, block, (points - self.pivots[k])[None])
        return out

    def _fill(self, out: np.ndarray, rows, lever: np.ndarray) -> None:
        """``out[rows]``: the linear velocity plus angular velocity x ``lever`` ((P or 1, K, 3, N)) of these parameters."""
        w, v = self.angular[rows, None], self.linear[rows, None]  # (P, 1, 3, N)
        for c, (a, b) in enumerate(((1, 2), (2, 0), (0, 1))):
            component = w[:, :, a] * lever[:, :, b]
            component -= w[:, :, b] * lever[:, :, a]
            component += v[:, :, c]
            out[rows, ..., c] = component.transpose(0, 2, 1)

    def angular_rows(self) -> np.ndarray:
        """(Q, N, 3) the angular velocities, row-major (a view)."""
        return self.angular.transpose(0, 2, 1)


def parameter_twists(param: Parametrisation, phi: np.ndarray, state: ChainState, weight: float = 1.0) -> ParameterTwists:
    """The twists of the joint and base parameters at ``phi`` (the state computed with it).

    Args:
        weight: Factor on every twist (the measurement's 1 / sigma).
    """
    layout = _layout(param)
    local = weight * np.stack(_local_twists(layout, phi), axis=1)  # (Q, 2, 3): linear, angular
    n_rows = state.n_rows
    twists = np.empty((param.base_slice.stop, 2, 3, n_rows))
    first = layout.frame_blocks[0]  # fixed in the URDF root: constant over the rows
    twists[first] = rotate(state.frame_axes(-1), local[first].reshape(-1, 3)).reshape(-1, 2, 3, 1)
    for k, block in enumerate(layout.frame_blocks[1:], start=1):  # fixed in joint k - 1's frame
        rows = twists[block].reshape(-1, 3 * n_rows)  # a view: the product is written in place
        np.matmul(local[block].reshape(-1, 3), state.frame_axes(k - 1).reshape(3, -1), out=rows)
    pivots = np.concatenate([np.broadcast_to(state.frame_origin(-1), (1, 3, n_rows)), state.origins[:-1]])
    return ParameterTwists(twists[:, 0], twists[:, 1], pivots, layout.groups, layout.pivot_of)


@dataclass(frozen=True, eq=False, repr=False)  # arrays: neither compared nor printed
class _Layout:
    """Where each parameter's twist comes from: fixed by the parametrisation.

    Attributes:
        frame_blocks: Parameters fixed in joint k - 1's frame, for k = 0 .. n - 1
            (k = 0: the URDF root: the first joint and the base).
        groups: Contiguous parameter blocks and the frame (k) each is fixed in; ``pivot_of``: (Q,) that frame
            for each parameter.
        values: (L, 6) index in phi of each non-root link's theta, alpha, beta, a, b, d (-1: absent).
        previous_rotation, previous_translation: (L, 3, 3) and (L, 3), the previous
            axis frame of each non-root link (in the previous joint's frame).
        rows: (Qj,) each non-root joint parameter's index in phi.
        direction, point: (Qj,) its direction and point in the links' tables (point -1: a slide).
        constant_linear, constant_angular: (Q, 3) the twists that do not depend on phi
            (first joint, base), zero elsewhere.
    """

    frame_blocks: tuple[slice | np.ndarray, ...]
    groups: tuple[tuple[slice, int], ...]
    pivot_of: np.ndarray
    values: np.ndarray
    previous_rotation: np.ndarray
    previous_translation: np.ndarray
    rows: np.ndarray
    direction: np.ndarray
    point: np.ndarray
    constant_linear: np.ndarray
    constant_angular: np.ndarray


#: Layouts of the live parametrisations, by identity (they hold arrays and do not hash).
_LAYOUTS: dict[int, _Layout] = {}


def _layout(param: Parametrisation) -> _Layout:
    """The parametrisation's layout, built once for as long as the parametrisation lives."""
    key = id(param)
    if key not in _LAYOUTS:
        _LAYOUTS[key] = _build_layout(param)
        weakref.finalize(param, _LAYOUTS.pop, key, None)  # the id may be reused once it is gone
    return _LAYOUTS[key]


def _build_layout(param: Parametrisation) -> _Layout:
    q = param.base_slice.stop
    constant_linear, constant_angular = np.zeros((q, 3)), np.zeros((q, 3))
    first, first_block = param.links[0], param.joint_slices[0]
    axis = first.nominal_placement.rotation @ first.joint.axis  # its own offset leaves the axis in place
    if first.joint.prismatic:
        constant_linear[first_block.start] = axis
    else:
        constant_angular[first_block.start] = axis
        constant_linear[first_block.start] = np.cross(first.nominal_placement.translation, axis)
    base = param.base_slice  # B exp6(delta), delta in the URDF root frame
    constant_linear[base.start : base.start + 3] = np.eye(3)
    constant_angular[base.start + 3 : base.stop] = np.eye(3)

    values, prev_r, prev_t, rows, direction, point = [], [], [], [], [], []
    for j, (link, block) in enumerate(zip(param.links[1:], param.joint_slices[1:])):
        index = dict(zip(link.kinds, range(block.start, block.stop)))
        values.append([index.get(kind, -1) for kind in _LINK_VALUES])
        prev_r.append(link.previous_axis_frame.rotation)
        prev_t.append(link.previous_axis_frame.translation)
        for kind, i in index.items():
            d, p = (_ZK, None if link.joint.prismatic else _OK) if kind == "offset" else _KIND_TWIST[kind]
            rows.append(i)
            direction.append(5 * j + d)
            point.append(-1 if p is None else 2 * j + p)
    groups = ((first_block, 0), (base, 0), *((block, k) for k, block in enumerate(param.joint_slices[1:], start=1)))
    frame_blocks = (np.r_[np.arange(first_block.start, first_block.stop), np.arange(base.start, base.stop)],
                    *param.joint_slices[1:])
    pivot_of = np.zeros(q, dtype=int)
    for block, k in groups:
        pivot_of[block] = k
    return _Layout(
        frame_blocks, groups, pivot_of, np.array(values, dtype=int).reshape(-1, 6),
        np.array(prev_r, dtype=float).reshape(-1, 3, 3), np.array(prev_t, dtype=float).reshape(-1, 3),
        np.array(rows, dtype=int), np.array(direction, dtype=int), np.array(point, dtype=int),
        constant_linear, constant_angular,
    )


def _local_twists(layout: _Layout, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Q, 3) linear and angular twists, each in its own frame (about that frame's origin).

    A turn about the line through ``c`` along ``u`` is ``(c x u, u)``, a
    slide along ``u`` is ``(u, 0)``; all non-root links are evaluated together.
    """
    linear, angular = layout.constant_linear.copy(), layout.constant_angular.copy()
    if not len(layout.rows):
        return linear, angular
    v = np.where(layout.values >= 0, phi[layout.values], 0.0)
    theta, alpha, beta, a, b, d = v.T
    ct, st, ca, sa, cb, sb = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    zero, one = np.zeros_like(theta), np.ones_like(theta)
    x1 = np.stack([ct, st, zero], axis=1)
    y1 = np.stack([-st, ct, zero], axis=1)
    y2 = np.stack([-st * ca, ct * ca, sa], axis=1)  # Hayati's beta axis, after theta and alpha
    z_alpha = np.stack([st * sa, -ct * sa, ca], axis=1)
    z0 = np.stack([zero, zero, one], axis=1)
    zk = sb[:, None] * x1 + cb[:, None] * z_alpha  # this joint's axis: after theta, alpha, beta
    in_axis_frame = np.stack([z0, x1, y1, y2, zk], axis=1)  # (L, 5, 3)
    directions = in_axis_frame @ layout.previous_rotation.transpose(0, 2, 1)  # in the previous joint's frame
    # The axis frame origin from the link transform itself, not from joint k's frame,
    # which a prismatic joint k has already slid along its axis.
    step = a[:, None] * x1 + b[:, None] * y1 + d[:, None] * z0
    ok = layout.previous_translation + np.einsum("lij,lj->li", layout.previous_rotation, step)
    points = np.stack([layout.previous_translation, ok], axis=1).reshape(-1, 3)
    u = directions.reshape(-1, 3)[layout.direction]
    turns = layout.point >= 0
    c = points[np.where(turns, layout.point, 0)]
    moment = np.stack([c[:, 1] * u[:, 2] - c[:, 2] * u[:, 1], c[:, 2] * u[:, 0] - c[:, 0] * u[:, 2],
                       c[:, 0] * u[:, 1] - c[:, 1] * u[:, 0]], axis=1)
    linear[layout.rows] = np.where(turns[:, None], moment, u)
    angular[layout.rows] = np.where(turns[:, None], u, 0.0)
    return linear, angular
