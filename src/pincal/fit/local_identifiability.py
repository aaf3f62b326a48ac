"""Identifiability of a problem whose local blocks are kept apart (many markers): the same rule, on the arrowhead.

:func:`pincal.fit.identifiability.identify` keeps columns in an order of
preference when they are not, to a tolerance, combinations of the columns
kept before (QR with a prescribed pivot order), on the unit-norm Jacobian.
The distance of a column to the span of others depends only on the Gram
matrix ``H`` of the columns; here ``H`` is the arrowhead of
:mod:`pincal.fit.local_blocks` and is never formed whole. A column's distance
is the square root of the diagonal of the Schur complement of the columns
kept before it:

- global columns: of the reduced matrix ``A - sum_b B_b D_b^{-1} B_b^T``
  over the local blocks kept so far, conditioned on the kept globals;
- a local block's columns: of ``D_b - B_b^T S_K^{-1} B_b`` (``S_K``: the
  reduced matrix on the kept globals), since blocks share no residual and
  meet only through the globals.

The merges of unidentifiable columns, the noise-level test
(:mod:`pincal.fit.weak_directions`: the covariance of the free globals is
the inverse of the reduced matrix) and the singular values follow from the
same pieces.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from functools import partial

import numpy as np

from pincal.fit.identifiability import Identifiability, Unidentifiable, preference_groups
from pincal.fit.local_blocks import ArrowNormal, LocalFamily, NotLocal, arrowhead_eigenvalues, pseudo_inverse
from pincal.fit.weak_directions import NoiseLevelTest
from pincal.model.parametrisation import Parametrisation


def identify_split(
    splits: Sequence,
    family: LocalFamily,
    param: Parametrisation,
    candidates: np.ndarray | None = None,
    tolerance: float = 1e-6,
    noise_level: NoiseLevelTest | None = None,
    symmetries: Sequence[np.ndarray] = (),
    normal: ArrowNormal | None = None,
) -> Identifiability:
    """:func:`~pincal.fit.identifiability.identify` of split Jacobians (no gauge: the scale is seen).

    ``normal``: their normal equations, if the caller has them already.

    Raises:
        NotLocal: A symmetry direction turns the residuals (fixed points): the dense path handles it.
    """
    normal = ArrowNormal.of(splits, family) if normal is None else normal
    norms = np.sqrt(np.maximum(normal.diagonal(family), 0.0))
    for direction in symmetries:
        image = np.concatenate([s.apply(family, direction) for s in splits])
        if np.linalg.norm(image) >= 1e-10 * np.linalg.norm(direction * norms):
            raise NotLocal("a symmetry of the fixed points turns the residuals")
    allowed = np.ones(param.size, bool) if candidates is None else np.asarray(candidates, bool)
    zero = norms <= 1e-12 * max(norms.max(), 1e-300)
    gram = _UnitGram.of(normal, family, norms)
    free = gram.greedy(preference_groups(param), allowed & ~zero, tolerance)
    dependent = [i for i in range(param.size) if allowed[i] and not free[i]]
    merges = partial(_merges, gram, dependent, free.copy(), param.names)
    weak = ()
    if noise_level is not None:
        columns, covariance = gram.global_covariance(free, norms)
        free, weak = noise_level.apply_covariance(covariance, columns, free, param)
    result = Identifiability(free, param.names, weak, unidentifiable_of=merges)
    return replace(result, singular_values_of=partial(gram.singular_values, result.identified))


def _merges(gram: _UnitGram, dependent: list[int], free: np.ndarray, names: tuple[str, ...]) -> tuple[Unidentifiable, ...]:
    """What each dependent parameter merges with (for the report: computed when it asks)."""
    return tuple(gram.merge(i, free, names) for i in dependent)


class _UnitGram:
    """The arrowhead Gram matrix of the unit-norm columns: ``a`` (G, G), ``b`` (G, L, 3), ``d`` (L, 3, 3)."""

    def __init__(self, a: np.ndarray, b: np.ndarray, d: np.ndarray, family: LocalFamily) -> None:
        self.a, self.b, self.d, self.family = a, b, d, family

    @classmethod
    def of(cls, normal: ArrowNormal, family: LocalFamily, norms: np.ndarray) -> "_UnitGram":
        safe = np.where(norms > 0, norms, 1.0)
        sg, sl = family.split(1.0 / safe)
        return cls(normal.a * np.outer(sg, sg), normal.b * sg[:, None, None] * sl[None],
                   normal.d * sl[:, :, None] * sl[:, None, :], family)

    def greedy(self, groups, allowed: np.ndarray, tolerance: float) -> np.ndarray:
        """(P,) the columns kept, group by group in order (pivoting where the group says)."""
        family = self.family
        free = np.zeros(family.size, bool)
        reduced = self.a.copy()  # A less the local blocks kept so far
        kept: list[int] = []  # global positions kept, in order
        for group, pivot in groups:
            waiting = [i for i in group if allowed[i]]
            for run, local in _runs(waiting, family):
                if local and pivot:
                    raise NotLocal("a pivoted group holds local parameters")
                if local:
                    reduced = self._keep_locals(run, kept, reduced, tolerance, free)
                else:
                    kept += self._keep_globals(run, kept, reduced, pivot, tolerance, free)
        return free

    def _keep_globals(self, run, kept, reduced, pivot, tolerance, free) -> list[int]:
        positions = self.family.global_position[run]
        conditional = _conditional(reduced, positions, np.array(kept, dtype=int))
        out, waiting = [], list(range(len(run)))
        while waiting:
            lengths = np.sqrt(np.maximum(np.diag(conditional)[waiting], 0.0))
            k = int(np.argmax(lengths)) if pivot else 0
            i = waiting.pop(k)
            if lengths[k] > tolerance:
                conditional = conditional - np.outer(conditional[:, i], conditional[i]) / conditional[i, i]
                free[run[i]] = True
                out.append(int(positions[i]))
        return out

    def _keep_locals(self, run, kept, reduced, tolerance, free) -> np.ndarray:
        """Keep a run of local columns (whole blocks, in order); returns the reduced matrix with them eliminated."""
        family = self.family
        blocks = np.unique(family.block_of[run])
        wanted = np.zeros((len(blocks), 3), bool)
        order = {b: k for k, b in enumerate(blocks)}
        for i in run:
            wanted[order[family.block_of[i]], list(family.blocks[family.block_of[i]]).index(i)] = True
        kept_index = np.array(kept, dtype=int)
        start, base = 0, reduced[np.ix_(kept_index, kept_index)]
        taken = np.zeros_like(wanted)
        while start < len(blocks):
            # Blocks from `start` on, each assumed to keep every wanted column: exact up to the first that does not.
            part = blocks[start:]
            border = self.b[kept_index][:, part]  # (k, n, 3)
            eliminated = _eliminated(border, self.d[part], wanted[start:])  # (n, k, k), each block's B D^-1 B^T
            before = base[None] - np.concatenate([np.zeros((1,) + base.shape), np.cumsum(eliminated, axis=0)[:-1]])
            inverse = np.linalg.pinv(before, hermitian=True) if kept_index.size else before
            if kept_index.size:
                across = border.transpose(1, 0, 2)  # (n, k, 3)
                conditional = self.d[part] - np.matmul(np.matmul(across.transpose(0, 2, 1), inverse), across)
            else:
                conditional = self.d[part].copy()
            chosen = _greedy_blocks(conditional, wanted[start:], tolerance)
            differs = np.flatnonzero(np.any(chosen != wanted[start:], axis=1))
            stop = len(part) if not differs.size else int(differs[0]) + 1
            taken[start : start + stop] = chosen[:stop]
            base = base - _eliminated_sum(border[:, :stop], self.d[part[:stop]], chosen[:stop])
            start += stop
        free[family.blocks[blocks][taken]] = True
        return reduced - _eliminated_sum(self.b[:, blocks], self.d[blocks], taken)

    def merge(self, i: int, free: np.ndarray, names: tuple[str, ...]) -> Unidentifiable:
        """What the dependent column ``i`` is a combination of (the least-squares coefficients on the free columns)."""
        family = self.family
        if not free.any() or self._norm(i) == 0.0:
            return Unidentifiable(names[i], ())
        free_global, free_local = family.split(free)
        index = np.flatnonzero(free_global)
        if family.block_of[i] < 0:
            p = family.global_position[i]
            v_global, v_local = self.a[index, p], self.b[p] * free_local
        else:
            b, j = family.block_of[i], list(family.blocks[family.block_of[i]]).index(i)
            v_global = self.b[index, b, j]
            v_local = np.zeros(free_local.shape)
            v_local[b] = self.d[b, :, j] * free_local[b]
        border, blocks = self.b[index] * free_local[None], _held_identity(self.d, free_local)
        inverse = np.linalg.inv(blocks)
        coupled = np.einsum("gbi,bij->gbj", border, inverse)
        schur = self.a[np.ix_(index, index)] - coupled.reshape(len(index), -1) @ border.reshape(len(index), -1).T
        c_global = pseudo_inverse(schur) @ (v_global - np.einsum("gbj,bj->g", coupled, v_local))
        c_local = np.einsum("bij,bj->bi", inverse, v_local - np.einsum("gbi,g->bi", border, c_global))
        coefficients = family.join(np.bincount(index, c_global, family.global_index.size), c_local)[free]
        kept = np.flatnonzero(free)
        strength = np.abs(coefficients)
        order = [j for j in np.argsort(-strength) if strength[j] > 0.05 * strength.max()][:6]
        return Unidentifiable(names[i], tuple(names[kept[j]] for j in order))

    def _norm(self, i: int) -> float:
        family = self.family
        if family.block_of[i] < 0:
            return float(self.a[family.global_position[i], family.global_position[i]])
        b = family.block_of[i]
        j = list(family.blocks[b]).index(i)
        return float(self.d[b, j, j])

    def global_covariance(self, free: np.ndarray, norms: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The free globals' indices and their covariance from the data alone at unit noise, in parameter units."""
        family = self.family
        free_global, free_local = family.split(free)
        index = np.flatnonzero(free_global)
        border = self.b[index] * free_local[None]
        coupled = np.einsum("gbi,bij->gbj", border, np.linalg.inv(_held_identity(self.d, free_local)))
        schur = self.a[np.ix_(index, index)] - coupled.reshape(len(index), -1) @ border.reshape(len(index), -1).T
        columns = family.global_index[index]
        return columns, pseudo_inverse(schur) / np.outer(norms[columns], norms[columns])

    def singular_values(self, identified: np.ndarray) -> np.ndarray:
        """Singular values of the unit-norm Jacobian on the ``identified`` columns, largest first.

        Marker blocks of measured positions have ``D_b = I`` (the tool axes are
        orthonormal): the local space less the border's row space then holds
        eigenvalue 1 only, and the others are those of a matrix of twice the
        globals' size. Other blocks: the eigenvalues of the whole Gram matrix.
        """
        family = self.family
        on_global, on_local = family.split(identified)
        index = np.flatnonzero(on_global)
        whole = np.any(on_local, axis=1)
        values = None
        if np.all(on_local[whole]):  # whole blocks: the identity's eigenspace can be set aside
            values = arrowhead_eigenvalues(self.a[np.ix_(index, index)], self.b[index][:, whole].reshape(len(index), -1),
                                           self.d[whole])
        if values is None:
            values = np.linalg.eigvalsh(self._dense(index, on_local)) if index.size + on_local.sum() else np.zeros(0)
        return np.sqrt(np.maximum(np.sort(values)[::-1], 0.0))

    def _dense(self, index: np.ndarray, on_local: np.ndarray) -> np.ndarray:
        blocks = np.flatnonzero(np.any(on_local, axis=1))
        full = np.zeros((len(index) + 3 * len(blocks),) * 2)
        n = len(index)
        full[:n, :n] = self.a[np.ix_(index, index)]
        full[:n, n:] = self.b[index][:, blocks].reshape(n, -1)
        full[n:, :n] = full[:n, n:].T
        for k, b in enumerate(blocks):
            full[n + 3 * k : n + 3 * k + 3, n + 3 * k : n + 3 * k + 3] = self.d[b]
        keep = np.concatenate([np.ones(n, bool), on_local[blocks].reshape(-1)])
        return full[np.ix_(keep, keep)]


def _runs(indices: list[int], family: LocalFamily) -> list[tuple[list[int], bool]]:
    """The indices cut into maximal runs of global and of local parameters, in order."""
    out: list[tuple[list[int], bool]] = []
    for i in indices:
        local = bool(family.block_of[i] >= 0)
        if out and out[-1][1] == local:
            out[-1][0].append(i)
        else:
            out.append(([i], local))
    return out


def _conditional(matrix: np.ndarray, columns: np.ndarray, given: np.ndarray) -> np.ndarray:
    """The Gram matrix of ``columns`` less their part in the span of ``given`` (a Schur complement)."""
    block = matrix[np.ix_(columns, columns)]
    if not given.size:
        return block.copy()
    cross = matrix[np.ix_(given, columns)]
    return block - cross.T @ pseudo_inverse(matrix[np.ix_(given, given)], 1e-30) @ cross


def _held_identity(d: np.ndarray, free_local: np.ndarray) -> np.ndarray:
    """The local blocks with the held coordinates' rows and columns replaced by the identity's."""
    mask = free_local[:, :, None] & free_local[:, None, :]
    return np.where(mask, d, 0.0) + np.eye(3) * (~free_local)[:, :, None]


def _eliminated(border: np.ndarray, d: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """(n, k, k) per block ``B_b D_b^{-1} B_b^T`` on its kept columns (border (k, n, 3), d (n, 3, 3))."""
    masked = (border * kept[None]).transpose(1, 0, 2)  # (n, k, 3)
    inverse = np.linalg.inv(_held_identity(d, kept))
    return np.matmul(np.matmul(masked, inverse), masked.transpose(0, 2, 1))


def _eliminated_sum(border: np.ndarray, d: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """(k, k) the sum over blocks of ``B_b D_b^{-1} B_b^T`` on their kept columns (one matrix product)."""
    masked = border * kept[None]
    coupled = np.matmul(masked.transpose(1, 0, 2), np.linalg.inv(_held_identity(d, kept))).transpose(1, 0, 2)
    k, width = border.shape[0], 3 * border.shape[1]
    return coupled.reshape(k, width) @ masked.reshape(k, width).T


def _greedy_blocks(conditional: np.ndarray, wanted: np.ndarray, tolerance: float) -> np.ndarray:
    """(n, 3) the columns kept of each block, in order x, y, z, from their (n, 3, 3) conditional Gram matrices."""
    c = conditional.copy()
    kept = np.zeros_like(wanted)
    for j in range(3):
        length = np.sqrt(np.maximum(c[:, j, j], 0.0))
        take = wanted[:, j] & (length > tolerance)
        kept[:, j] = take
        pivot = np.where(take, c[:, j, j], 1.0)
        update = c[:, :, j, None] * c[:, None, j, :] / pivot[:, None, None]
        c = c - np.where(take[:, None, None], update, 0.0)
    return kept
