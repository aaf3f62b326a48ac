"""The Schur complement of an arrowhead system: steps, eigenvalues and the covariance without the whole matrix.

The systems come from :class:`pincal.fit.local_blocks.ArrowNormal`: a dense
block on the global parameters, a border, and 3 x 3 blocks on the local
ones (see that module for where they come from and why).
"""

from __future__ import annotations

import numpy as np

from pincal.records import dataclass


@dataclass(frozen=True, eq=False, repr=False)
class Restricted:
    """An arrowhead system on the free parameters with unit-norm columns (see :meth:`ArrowNormal.restricted`).

    Attributes:
        a, b, d, g_global, g_local: As :class:`ArrowNormal`'s, scaled; held locals have ``d = I`` and no coupling.
        index: (F_g,) the free globals' positions in the family's ``global_index``.
        free_local: (L, 3) the free locals.
        scale_global: (F_g,) the factor from a scaled step to parameter units.
        scale_local: (L, 3) the same (zero where held).
    """

    a: np.ndarray
    b: np.ndarray
    d: np.ndarray
    g_global: np.ndarray
    g_local: np.ndarray
    index: np.ndarray
    free_local: np.ndarray
    scale_global: np.ndarray
    scale_local: np.ndarray

    @property
    def n_free(self) -> int:
        return int(self.index.size + self.free_local.sum())

    def delta(self, family, x_global: np.ndarray, x_local: np.ndarray) -> np.ndarray:
        """(P,) a scaled solution in parameter units (zero on the held parameters)."""
        full_global = np.zeros(family.global_index.size)
        full_global[self.index] = x_global * self.scale_global
        return family.join(full_global, x_local * self.scale_local)

    def schur(self, damping: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``S = A + damping I - B (D + damping I)^{-1} B^T``, ``(D + damping I)^{-1}`` and ``B (D + damping I)^{-1}``."""
        inverse = np.linalg.inv(self.d + damping * np.eye(3))
        coupled = np.matmul(self.b.transpose(1, 0, 2), inverse).transpose(1, 0, 2)  # B D^-1, (G, L, 3)
        flat, border = coupled.reshape(len(self.a), -1), self.b.reshape(len(self.a), -1)
        return self.a + damping * np.eye(len(self.a)) - flat @ border.T, inverse, coupled

    def solve(self, damping: float = 0.0, rcond: float = 1e-24) -> tuple[np.ndarray, np.ndarray]:
        """(F_g,) and (L, 3) scaled solution of ``(H + damping I) x = g`` (pseudo-inverse of a singular ``S``)."""
        s, inverse, coupled = self.schur(damping)
        rhs = self.g_global - np.einsum("gbj,bj->g", coupled, self.g_local)
        x_global = pseudo_solve(s, rhs, rcond)
        x_local = np.einsum("bij,bj->bi", inverse, self.g_local - np.einsum("gbi,g->bi", self.b, x_global))
        return x_global, x_local

    def quadratic(self, x_global: np.ndarray, x_local: np.ndarray) -> float:
        """``x^T H x`` for a scaled step."""
        return float(x_global @ self.a @ x_global + 2.0 * np.einsum("g,gbi,bi->", x_global, self.b, x_local)
                     + np.einsum("bi,bij,bj->", x_local, self.d, x_local))

    def matvec(self, x: np.ndarray) -> np.ndarray:
        """``H x`` for ``x`` the (F_g + 3 L,) stacked scaled vector (for the largest eigenvalue)."""
        n = len(self.a)
        x_global, x_local = x[:n], x[n:].reshape(-1, 3)
        top = self.a @ x_global + np.einsum("gbi,bi->g", self.b, x_local)
        bottom = np.einsum("gbi,g->bi", self.b, x_global) + np.einsum("bij,bj->bi", self.d, x_local)
        return np.concatenate([top, bottom.reshape(-1)])

    def largest_eigenvalue(self) -> float:
        """The largest eigenvalue of the scaled ``H`` (for the damping's first value)."""
        values = arrowhead_eigenvalues(self.a, self.b.reshape(len(self.a), -1), self.d)
        if values is not None:
            return float(values[-1])
        if len(self.a) + self.d.size // 3 <= DENSE_EIGENVALUES:
            return float(np.linalg.eigvalsh(self.dense())[-1])
        from scipy.sparse.linalg import LinearOperator, eigsh

        n = len(self.a) + self.d.size // 3
        operator = LinearOperator((n, n), matvec=self.matvec, dtype=float)
        return float(eigsh(operator, k=1, which="LA", tol=1e-14, v0=np.ones(n), return_eigenvectors=False)[0])

    def dense(self) -> np.ndarray:
        """The scaled ``H`` as one matrix (small systems only)."""
        n, blocks = len(self.a), len(self.d)
        out = np.zeros((n + 3 * blocks, n + 3 * blocks))
        out[:n, :n], out[:n, n:] = self.a, self.b.reshape(n, -1)
        out[n:, :n] = out[:n, n:].T
        for k in range(blocks):
            out[n + 3 * k : n + 3 * k + 3, n + 3 * k : n + 3 * k + 3] = self.d[k]
        return out

    def inverse(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The scaled ``H^{-1}``: its global block, its (F_g, L, 3) border and its (L, 3, L, 3) local block."""
        s, inverse, coupled = self.schur()
        s_inverse = pseudo_inverse(s)
        border = -np.einsum("gh,hbj->gbj", s_inverse, coupled)  # -S^-1 B D^-1
        flat = coupled.reshape(len(s), -1)
        local = flat.T @ s_inverse @ flat  # D^-1 B^T S^-1 B D^-1
        blocks = len(self.d)
        local = local.reshape(blocks, 3, blocks, 3)
        local[np.arange(blocks), :, np.arange(blocks), :] += inverse
        return s_inverse, border, local


#: Arrowheads up to this size have their eigenvalues from the whole matrix, larger ones by Lanczos.
DENSE_EIGENVALUES = 2000


def arrowhead_eigenvalues(a: np.ndarray, border: np.ndarray, d: np.ndarray) -> np.ndarray | None:
    """All eigenvalues (ascending) of ``[[a, border], [border^T, blockdiag(d)]]`` when every block of ``d`` is
    the identity (marker points of measured positions, unit-norm columns), else None.

    The local space less the border's row space is then an eigenspace of
    eigenvalue 1; the rest are the eigenvalues of ``[[a, U s], [s U^T, I]]``
    with ``border = U s W^T`` its thin decomposition: a matrix of at most
    twice the globals' size.
    """
    if not d.size or np.any(np.abs(d - np.eye(3)) > 1e-10):
        return None
    n_local = 3 * len(d)
    u, sigma, _ = np.linalg.svd(border, full_matrices=False)
    coupled = u * sigma
    small = np.block([[a, coupled], [coupled.T, np.eye(sigma.size)]])
    return np.sort(np.concatenate([np.linalg.eigvalsh(small), np.ones(n_local - sigma.size)]))


def pseudo_solve(matrix: np.ndarray, rhs: np.ndarray, rcond: float = 1e-24) -> np.ndarray:
    """``matrix^+ rhs`` of a symmetric matrix, eigenvalues below ``rcond`` of the largest dropped."""
    if not matrix.size:
        return np.zeros(0)
    values, vectors = np.linalg.eigh(matrix)
    keep = values > rcond * max(values[-1], 0.0)
    return vectors[:, keep] @ ((vectors[:, keep].T @ rhs) / values[keep])


def pseudo_inverse(matrix: np.ndarray, rcond: float = 1e-24) -> np.ndarray:
    if not matrix.size:
        return np.zeros((0, 0))
    values, vectors = np.linalg.eigh(matrix)
    keep = values > rcond * max(values[-1], 0.0)
    return (vectors[:, keep] / values[keep]) @ vectors[:, keep].T


def covariance(normal, family, free: np.ndarray) -> np.ndarray:
    """(P, P) ``H^{-1}`` on the ``free`` parameters in parameter units (zero elsewhere), by the Schur complement."""
    system = normal.restricted(family, free)
    global_block, border, local_block = system.inverse()
    index = family.global_index[system.index]
    scaled_global, scaled_local = system.scale_global, system.scale_local
    local_index = family.blocks[system.free_local]
    out = np.zeros((family.size, family.size))
    _place(out, index, index, global_block * np.outer(scaled_global, scaled_global))
    border = (border * scaled_global[:, None, None] * scaled_local[None])[:, system.free_local]
    _place(out, index, local_index, border)
    _place(out, local_index, index, border.T)
    free_local = system.free_local.reshape(-1)
    flat = local_block.reshape(free_local.size, free_local.size)
    flat *= scaled_local.reshape(-1)[:, None]
    flat *= scaled_local.reshape(-1)[None, :]
    if not free_local.all():
        flat = flat[np.ix_(free_local, free_local)]
    _place(out, local_index, local_index, flat)
    return out


def _place(out: np.ndarray, rows: np.ndarray, columns: np.ndarray, values: np.ndarray) -> None:
    """``out[rows, columns] = values``, by slices where the indices are ranges (markers: one block of phi)."""
    def as_slice(index):
        if index.size and np.array_equal(index, np.arange(index[0], index[0] + index.size)):
            return slice(int(index[0]), int(index[0]) + index.size)
        return None

    r, c = as_slice(rows), as_slice(columns)
    if r is not None and c is not None:
        out[r, c] = values
    elif rows.size and columns.size:
        out[np.ix_(rows, columns)] = values
