r"""Commands along a path of poses: each row seeded with the command of the last reached row before it.

Row by row, each pose's solution is found from the previous one's (a warm
start); on a redundant arm it is the solution nearest the previous command
along the self-motion, so every row depends on all rows before it. The same
rows are solved here in blocks, all rows of a block at once, in sweeps:

1. every row of the block starts from the command before the block;
2. each sweep re-solves the rows whose seed moved by more than
   :data:`SEED_TOLERANCE` since they were solved;
3. their new seeds are *predicted*: row ``i``'s command moves with its seed
   by the derivative of the solution, ``N_i`` (on a redundant arm the
   projector on the self-motion, zero on a non-redundant one), so the
   previous row's command is carried down the block by the recurrence
   ``c_i' = c_i + N_i (s_i' - s_i)`` before anything is solved again.

The sweeps stop when no seed moved: every row is then the solution from the
previous reached row's command, to :data:`SEED_TOLERANCE`, which is what the
row-by-row solve gives. On a non-redundant arm two or three sweeps do; on a
redundant one the prediction makes it a few more, not one per row.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

#: Rows of a path solved together (10,000 UR10 path rows: 0.98 s CPU in blocks of 64, 0.34 s in blocks of 512).
PATH_BLOCK = 512
#: The same on a redundant arm: its sweeps carry the self-motion down the block, and the prediction's error
#: grows with its length (10,000 Panda path rows: 1.1 s CPU in blocks of 128, 0.8 s of 256, 6.4 s of 512).
REDUNDANT_BLOCK = 256
#: A path row's seed is the previous row's command to this [rad] / [m].
SEED_TOLERANCE = 1e-8

#: solve(rows, seeds) -> (commands (m, n), residuals (m, 2), reasons, derivatives (m, n, n) of the commands
#: with respect to the seeds, or None where the arm is not redundant).
RowSolver = Callable[[np.ndarray, np.ndarray], tuple]


def path_commands(solve: RowSolver, n_rows: int, start: np.ndarray, redundant: bool, block: int | None = None):
    """Commands, residuals, reasons and seeds of a path of ``n_rows`` poses (see the module docstring).

    Args:
        solve: Solves the given rows from the given seeds.
        start: (n,) the first row's seed.
        redundant: The arm has a self-motion (more than 6 joints).
        block: Rows solved together (default :data:`PATH_BLOCK`, :data:`REDUNDANT_BLOCK` if redundant);
            1 is the row-by-row solve.
    """
    n_joints = start.size
    block = block or (REDUNDANT_BLOCK if redundant else PATH_BLOCK)
    commands, residuals = np.full((n_rows, n_joints), np.nan), np.full((n_rows, 2), np.nan)
    derivatives = np.zeros((n_rows, n_joints, n_joints))
    reasons: list[str | None] = [None] * n_rows
    seeds = np.empty((n_rows, n_joints))
    last = start.copy()
    for first in range(0, n_rows, block):
        rows = np.arange(first, min(n_rows, first + block))
        todo, todo_seeds = rows, np.tile(last, (len(rows), 1))
        # Each sweep makes at least its first moved row final (it is solved from the final command before it).
        for _ in range(len(rows)):
            command, residual, why, derivative = solve(todo, todo_seeds)
            seeds[todo], commands[todo], residuals[todo] = todo_seeds, command, residual
            if derivative is not None:
                derivatives[todo] = derivative
            for i, reason in zip(todo, why):
                reasons[i] = reason
            block_reasons = [reasons[i] for i in rows]
            previous = last_reached(commands[rows], block_reasons, last)
            moved = np.max(np.abs(previous - seeds[rows]), axis=1) > SEED_TOLERANCE
            if not moved.any():
                break
            predicted = _predicted_seeds(commands[rows], derivatives[rows], seeds[rows], block_reasons, last)
            first_moved = int(np.argmax(moved))
            predicted[first_moved] = previous[first_moved]
            todo, todo_seeds = rows[moved], predicted[moved]
        last = last_reached(commands[rows], [reasons[i] for i in rows], last)[-1]
        if reasons[rows[-1]] is None:
            last = commands[rows[-1]]
    return commands, residuals, reasons, seeds


def last_reached(commands: np.ndarray, reasons: list, start: np.ndarray) -> np.ndarray:
    """(m, n) per row, the command of the last reached row before it (``start`` before any)."""
    out = np.empty_like(commands)
    current = start
    for i, reason in enumerate(reasons):
        out[i] = current
        if reason is None:
            current = commands[i]
    return out


def _predicted_seeds(commands, derivatives, seeds, reasons, start) -> np.ndarray:
    """(m, n) each row's seed when every command moves with its seed: ``c_i + N_i (s_i' - s_i)`` down the block."""
    out = np.empty_like(commands)
    current = start
    for i, reason in enumerate(reasons):
        out[i] = current
        if reason is None:
            current = commands[i] + derivatives[i] @ (current - seeds[i])
    return out
