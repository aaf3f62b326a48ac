r"""Parameters local to a few rows (marker points, planes, fixed points), kept apart in the normal equations.

Each marker's three coordinates touch only the residuals of that marker;
each plane's, those of its contacts; each fixed point's, those of its
visits. With many of them (a photogrammetry target field, a dense marker
cloud) the dense Jacobian is mostly zeros, and its normal matrix is an
*arrowhead*: a dense block ``A`` on the other (global) parameters, a border
``B``, and a block-diagonal ``D`` of 3 x 3 blocks, one per local block:

.. math:: H = \begin{pmatrix} A & B \\ B^T & D \end{pmatrix}, \quad
          g = \begin{pmatrix} g_g \\ g_l \end{pmatrix}.

Eliminating the local blocks (the Schur complement, as bundle adjusters and
Ceres do) leaves the small system ``S x_g = g_g - B D^{-1} g_l`` with
``S = A - B D^{-1} B^T``; each block then follows alone,
``x_l = D^{-1} (g_l - B^T x_g)``. This is exact: the same steps, the same
covariance (``S^{-1}`` for the globals; ``D^{-1} + D^{-1} B^T S^{-1} B D^{-1}``
for the locals) as the dense normal equations, without forming them.

:class:`LocalFamily` says which blocks are eliminated, :class:`SplitJacobian`
holds a residual block's Jacobian in that form (dense on the globals, three
values per residual on its one local block), :class:`ArrowNormal` the normal
equations. Where the local parameters are few (:data:`LOCAL_MIN`) the dense
path is simpler and as fast: it is kept.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from functools import cached_property

import numpy as np

from pincal.records import dataclass
from pincal.errors import PincalError
from pincal.model.parametrisation import Parametrisation
from pincal.model.split_jacobian import RawSplit
from pincal.fit.schur import Restricted, arrowhead_eigenvalues, covariance, pseudo_inverse, pseudo_solve

#: Below this many local parameters the dense path is taken (it is as fast, and simpler).
LOCAL_MIN = 60


class NotLocal(PincalError):
    """A residual touches two blocks of the family (a scale bar between two markers, a distance between two
    points): the family cannot be eliminated block by block, and the dense path is taken."""


@dataclass(frozen=True, eq=False, repr=False)  # arrays: neither compared nor printed
class LocalFamily:
    """The blocks of three parameters eliminated from the normal equations.

    Attributes:
        kind: ``"tool"`` (marker points), ``"plane"`` or ``"point"``.
        blocks: (L, 3) index in phi of each block's parameters.
        global_index: (G,) index in phi of every other parameter, in order.
        size: Length of phi.
    """

    kind: str
    blocks: np.ndarray
    global_index: np.ndarray
    size: int

    @property
    def n_blocks(self) -> int:
        return len(self.blocks)

    @cached_property
    def block_of(self) -> np.ndarray:
        """(P,) the block of each parameter (-1: a global one)."""
        out = np.full(self.size, -1)
        out[self.blocks] = np.arange(self.n_blocks)[:, None]
        return out

    @cached_property
    def global_position(self) -> np.ndarray:
        """(P,) the position of each global parameter in ``global_index`` (-1: a local one)."""
        out = np.full(self.size, -1)
        out[self.global_index] = np.arange(self.global_index.size)
        return out

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(G,) and (L, 3) parts of a (P,) vector."""
        return x[self.global_index], x[self.blocks]

    def join(self, x_global: np.ndarray, x_local: np.ndarray) -> np.ndarray:
        """The (P,) vector of its two parts."""
        out = np.zeros(self.size)
        out[self.global_index], out[self.blocks] = x_global, x_local
        return out


def local_family(param: Parametrisation, minimum: int | None = None) -> LocalFamily | None:
    """The largest family of local blocks (markers, planes or points) if it has ``minimum`` (default
    :data:`LOCAL_MIN`) parameters or more."""
    minimum = LOCAL_MIN if minimum is None else minimum
    views = [(s.param, s.indices) for s in param.sessions] or [(param, np.arange(param.size))]
    found = {}
    for kind, block in (("tool", "tool_slice"), ("plane", "plane_slice"), ("point", "point_slice")):
        indices = {tuple(i) for view, where in views for i in where[getattr(view, block)].reshape(-1, 3)}
        found[kind] = np.array(sorted(indices), dtype=int).reshape(-1, 3)
    kind = max(found, key=lambda k: found[k].size)
    blocks = found[kind]
    if blocks.size < minimum:
        return None
    rest = np.setdiff1d(np.arange(param.size), blocks.reshape(-1))
    return LocalFamily(kind, blocks, rest, param.size)


@dataclass(frozen=True, eq=False, repr=False)
class SplitJacobian:
    """A residual block's weighted residuals and Jacobian, with a family's local columns kept apart.

    Attributes:
        residual: (M,) weighted residuals.
        dense: (M, G) the Jacobian on the family's global parameters.
        block: (M,) the local block each residual touches (-1: none).
        local: (M, 3) its Jacobian on that block's three parameters (zero where none).
    """

    residual: np.ndarray
    dense: np.ndarray
    block: np.ndarray
    local: np.ndarray
    grid: tuple[int, int] | None = None

    @classmethod
    def from_dense(cls, residual: np.ndarray, jacobian: np.ndarray, family: LocalFamily) -> "SplitJacobian":
        """The split of a dense (M, P) Jacobian.

        Raises:
            NotLocal: A residual touches two blocks of the family.
        """
        local = jacobian[:, family.blocks.reshape(-1)].reshape(len(residual), family.n_blocks, 3)
        touched = np.any(local != 0.0, axis=2)
        if np.any(touched.sum(axis=1) > 1):
            raise NotLocal(f"a residual touches two {family.kind} blocks")
        block = np.where(touched.any(axis=1), np.argmax(touched, axis=1), -1)
        values = local[np.arange(len(residual)), np.maximum(block, 0)] * (block >= 0)[:, None]
        return cls(residual, np.ascontiguousarray(jacobian[:, family.global_index]), block, values)

    @classmethod
    def from_raw(cls, raw: RawSplit, family: LocalFamily) -> "SplitJacobian":
        """A model's own split in the family's numbering (whole-vector indices).

        Raises:
            NotLocal: A column the model holds dense is local in the family, or its blocks are not the family's.
        """
        positions = family.global_position[raw.columns]
        touched = np.any(raw.dense != 0.0, axis=0)
        if np.any((positions < 0) & touched):
            raise NotLocal(f"a dense column of the model is a {family.kind} parameter")
        block = np.where(raw.block_start >= 0, family.block_of[np.maximum(raw.block_start, 0)], -1)
        if np.any((raw.block_start >= 0) & (block < 0)):
            raise NotLocal(f"the model's local blocks are not {family.kind} blocks")
        if positions.size == family.global_index.size and np.array_equal(positions, np.arange(positions.size)):
            dense = raw.dense
        else:
            dense = np.zeros((len(raw.residual), family.global_index.size))
            dense[:, positions[positions >= 0]] = raw.dense[:, positions >= 0]
        return cls(raw.residual, dense, block, raw.local, raw.grid)

    @property
    def n_residuals(self) -> int:
        return self.residual.size

    def scaled(self, factors: np.ndarray) -> "SplitJacobian":
        """Every residual and Jacobian row times its (M,) factor (a robust loss's reweighting)."""
        return replace(self, residual=self.residual * factors, dense=self.dense * factors[:, None],
                       local=self.local * factors[:, None])

    def rows(self, keep: np.ndarray) -> "SplitJacobian":
        """The residuals ``keep`` (a mask or indices)."""
        grid = None
        if self.grid is not None and np.asarray(keep).dtype == bool:
            by_row = np.asarray(keep).reshape(self.grid[0], -1)
            if np.all(by_row.all(axis=1) | ~by_row.any(axis=1)):  # whole rows of the grid: still a grid
                grid = (int(by_row[:, 0].sum()), self.grid[1])
        return SplitJacobian(self.residual[keep], self.dense[keep], self.block[keep], self.local[keep], grid)

    def apply(self, family: LocalFamily, x: np.ndarray) -> np.ndarray:
        """(M,) the Jacobian times a (P,) vector."""
        x_global, x_local = family.split(x)
        out = self.dense @ x_global
        seen = self.block >= 0
        out[seen] += np.einsum("mi,mi->m", self.local[seen], x_local[self.block[seen]])
        return out

    def to_dense(self, family: LocalFamily) -> np.ndarray:
        """(M, P) the dense Jacobian (for checks on small problems)."""
        out = np.zeros((self.n_residuals, family.size))
        out[:, family.global_index] = self.dense
        seen = np.flatnonzero(self.block >= 0)
        out[seen[:, None], family.blocks[self.block[seen]]] = self.local[seen]
        return out


@dataclass(frozen=True, eq=False, repr=False)
class ArrowNormal:
    """The normal equations ``J^T J``, ``J^T r`` of split Jacobians, in arrowhead form.

    Attributes:
        a: (G, G) on the global parameters.
        b: (G, L, 3) between the globals and each local block.
        d: (L, 3, 3) each local block's own.
        g_global: (G,) ``J^T r`` on the globals.
        g_local: (L, 3) on the local blocks.
    """

    a: np.ndarray
    b: np.ndarray
    d: np.ndarray
    g_global: np.ndarray
    g_local: np.ndarray

    @classmethod
    def of(cls, splits: Sequence[SplitJacobian], family: LocalFamily) -> "ArrowNormal":
        n_global, n_blocks = family.global_index.size, family.n_blocks
        a, b = np.zeros((n_global, n_global)), np.zeros((n_global, n_blocks, 3))
        d, g_global, g_local = np.zeros((n_blocks, 3, 3)), np.zeros(n_global), np.zeros((n_blocks, 3))
        for s in splits:
            a += s.dense.T @ s.dense
            g_global += s.dense.T @ s.residual
            if s.grid is not None:
                _add_grid(s, b, d, g_local)
                continue
            rows = np.flatnonzero(s.block >= 0)
            if not rows.size:
                continue
            rows = rows[np.argsort(s.block[rows], kind="stable")]  # each block's rows together
            block, local = s.block[rows], s.local[rows]
            present, starts = np.unique(block, return_index=True)
            dense = s.dense[rows]
            for i in range(3):
                b[:, present, i] += np.add.reduceat(dense * local[:, i, None], starts, axis=0).T
                g_local[:, i] += np.bincount(block, local[:, i] * s.residual[rows], n_blocks)
                for j in range(i, 3):
                    d[:, i, j] += np.bincount(block, local[:, i] * local[:, j], n_blocks)
        lower = np.tril_indices(3, -1)
        d[:, lower[0], lower[1]] = d[:, lower[1], lower[0]]
        return cls(a, b, d, g_global, g_local)

    def minus(self, other: "ArrowNormal") -> "ArrowNormal":
        return ArrowNormal(self.a - other.a, self.b - other.b, self.d - other.d, self.g_global - other.g_global,
                           self.g_local - other.g_local)

    def diagonal(self, family: LocalFamily) -> np.ndarray:
        """(P,) the diagonal of ``J^T J``: squared column norms."""
        return family.join(np.diag(self.a).copy(), np.diagonal(self.d, axis1=1, axis2=2).copy())

    def restricted(self, family: LocalFamily, free: np.ndarray) -> Restricted:
        """The system on the ``free`` parameters, columns scaled to unit norm (zero columns left unscaled)."""
        free_global, free_local = family.split(np.asarray(free, bool))
        norms = np.sqrt(np.maximum(self.diagonal(family), 0.0))
        scale = 1.0 / np.where(norms > 0, norms, 1.0)
        sg, sl = family.split(scale)
        free_local = free_local & (family.split(norms)[1] > 0)  # a column of zeros is held (a fold without its rows)
        sl = np.where(free_local, sl, 0.0)
        index = np.flatnonzero(free_global)
        sg = sg[index]
        a = self.a[np.ix_(index, index)] * np.outer(sg, sg)
        b = self.b[index] * sg[:, None, None] * sl[None]
        d = self.d * sl[:, :, None] * sl[:, None, :]
        d = d + np.eye(3) * (~free_local)[:, :, None]  # a held local parameter: a unit placeholder, coupled to nothing
        return Restricted(a, b, d, self.g_global[index] * sg, self.g_local * sl, index, free_local, sg, sl)


def _add_grid(s: SplitJacobian, b: np.ndarray, d: np.ndarray, g_local: np.ndarray) -> None:
    """Add a rows x blocks x 3 split's border, blocks and local gradient (by one batched product per block)."""
    rows, count = s.grid
    blocks = s.block[: 3 * count : 3]  # block k's number
    n_global = s.dense.shape[1]
    # The border sums over rows and coordinates in place: no block-major copy of the (M, G) dense Jacobian.
    b[:, blocks] += np.einsum("grkc,rkcj->gkj", s.dense.T.reshape(n_global, rows, count, 3),
                              s.local.reshape(rows, count, 3, 3), optimize=True)
    local = s.local.reshape(rows, count, 3, 3).transpose(1, 0, 2, 3).reshape(count, 3 * rows, 3)
    d[blocks] += np.matmul(local.transpose(0, 2, 1), local)
    g_local[blocks] += np.matmul(local.transpose(0, 2, 1), s.residual.reshape(rows, count, 3).transpose(1, 0, 2)
                                 .reshape(count, 3 * rows, 1))[..., 0]


__all__ = ["ArrowNormal", "LOCAL_MIN", "LocalFamily", "NotLocal", "RawSplit", "Restricted", "SplitJacobian",
           "arrowhead_eigenvalues", "covariance", "local_family", "pseudo_inverse", "pseudo_solve"]
