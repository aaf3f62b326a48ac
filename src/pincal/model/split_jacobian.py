"""A Jacobian with the columns of blocks local to a few rows kept apart (how a measurement model can give it).

A model whose residuals each touch at most one block of three parameters
(marker ``k``'s point: only the residuals of marker ``k``) can give its
Jacobian without the mostly-zero columns of those blocks: a dense part on
every other parameter and, per residual, its three values on its one block.
:mod:`pincal.fit.local_blocks` eliminates such blocks from the normal equations.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from pincal.records import dataclass


@dataclass(frozen=True, eq=False, repr=False)
class RawSplit:
    """A model's Jacobian split by itself, in the indices of the parametrisation it was evaluated on.

    Attributes:
        residual: (M,) weighted residuals.
        dense: (M, C) the columns ``columns`` (every parameter but the local ones).
        columns: (C,) their indices.
        block_start: (M,) the index of the first parameter of each residual's local block (-1: none).
        local: (M, 3) the Jacobian on that block's three parameters.
        grid: ``(N, K)`` when the residuals are rows x blocks x 3 in that order (every marker seen at every
            row: residual ``(n, k, c)`` on block ``k``), which lets the normal equations be summed by
            matrix products; None otherwise.
    """

    residual: np.ndarray
    dense: np.ndarray
    columns: np.ndarray
    block_start: np.ndarray
    local: np.ndarray
    grid: tuple[int, int] | None = None

    def mapped(self, indices: np.ndarray) -> "RawSplit":
        """The same in a larger vector: parameter ``i`` here is ``indices[i]`` there (a session's view)."""
        start = np.where(self.block_start >= 0, indices[np.maximum(self.block_start, 0)], -1)
        return replace(self, columns=indices[self.columns], block_start=start)
