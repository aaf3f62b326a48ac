"""Which parameters the data identifies, and what the others merge with.

Columns of the Jacobian are scaled to unit norm (so metres and radians
compare), then taken in a fixed order of preference (base, tool, then the
joints from root to tool): a column is identifiable if it is not, to
``tolerance``, a combination of the columns already kept. This is QR with a
prescribed pivot order; it keeps, among merged parameters, the one users
expect (a base pose rather than the first joint's offset, a marker point
rather than the last joint's offset). Work is done on the small triangular
factor ``R`` of ``J = QR``, which has the same column relations as ``J``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import field, replace
from functools import cached_property, partial

import numpy as np

from pincal.records import dataclass
from pincal.model.parametrisation import Parametrisation
from pincal.fit.weak_directions import NoiseLevelTest, WeakParameter

#: A scaled column whose distance to the span of those kept is below this is not identifiable.
RANK_TOLERANCE = 1e-6


@dataclass(frozen=True)
class Unidentifiable:
    """A parameter the data cannot tell apart from others.

    Attributes:
        name: The parameter.
        merges_with: The identifiable parameters whose combination it
            duplicates, strongest first (empty: it moves nothing measured).
    """

    name: str
    merges_with: tuple[str, ...]


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
class Identifiability:
    """The identifiable set of a calibration problem.

    What the unidentifiable parameters merge with and the singular values
    are for the report: they are computed from the decomposition the test
    made, on first use (model selection tests many candidates and reports one).

    Attributes:
        free: (P,) True for each parameter the solver moves: the exactly
            identifiable ones, less the weak ones when no prior holds them.
        names: All parameter names.
        weak: Parameters the exact rank allows but the data cannot pin down at
            its noise level (held at nominal; see :mod:`pincal.fit.weak_directions`).
        at_bound: Parameters the fit put on their bound and held there
            (compliances that the data would make negative): not free.
        unidentifiable: The others, with what they merge with.
        singular_values: Singular values of the scaled Jacobian restricted to
            the identifiable columns (as the test found them), largest first.
    """

    free: np.ndarray
    names: tuple[str, ...]
    weak: tuple[WeakParameter, ...] = ()
    at_bound: tuple[str, ...] = ()
    unidentifiable_of: Callable[[], tuple[Unidentifiable, ...]] = field(default=tuple, repr=False)
    singular_values_of: Callable[[], np.ndarray] = field(default=partial(np.zeros, 0), repr=False)

    @cached_property
    def unidentifiable(self) -> tuple[Unidentifiable, ...]:
        return self.unidentifiable_of()

    @cached_property
    def singular_values(self) -> np.ndarray:
        return self.singular_values_of()

    @cached_property
    def identified(self) -> np.ndarray:
        """(P,) True for each parameter the data identifies (free and not weak)."""
        weak = {w.name for w in self.weak}
        return self.free & np.array([n not in weak for n in self.names])

    @property
    def n_identifiable(self) -> int:
        """Parameters the data identifies (weak ones left to a prior not counted)."""
        return int(self.identified.sum())

    @property
    def identifiable_names(self) -> tuple[str, ...]:
        return tuple(n for n, f in zip(self.names, self.identified) if f)

    @property
    def condition_number(self) -> float:
        s = self.singular_values
        return float(s[0] / s[-1]) if s.size and s[-1] > 0 else float("inf")


def preference_order(param: Parametrisation) -> list[int]:
    """Parameter indices in the order identifiable columns are kept (see :func:`preference_groups`)."""
    return [i for group, _ in preference_groups(param) for i in group]


def preference_groups(param: Parametrisation) -> list[tuple[list[int], bool]]:
    """Groups of parameter indices in the order identifiable columns are kept, and whether to pivot in each.

    Planes and fixed points come before the bases: with contacts or fixed
    points only, the measurement frame is then the one left unidentified (a
    gauge: it stays where it started). Of several sessions' bases, the first
    session's comes last, so that a fixture's frame is fixed by the first
    placement and the others are placed relative to it. Within a base block
    the columns are taken most independent first: which component of a
    partly seen placement is held (a two-socket fixture cannot see its turn
    about the line through the sockets) is a choice of gauge, and holding the
    one that direction moves most keeps the rest well conditioned. Joint
    error weights come last: a term that duplicates geometry (the constant
    part of ``cos q`` of a joint that does not move is its encoder offset) is
    the one reported, merged with the geometric parameter.
    """
    blocks = [p.block for p in param.parameters]
    features = [i for i, b in enumerate(blocks) if b == "plane"] + [i for i, b in enumerate(blocks) if b == "point"]
    sessions: dict[str | None, list[int]] = {}
    for i, b in enumerate(blocks):
        if b == "base":
            sessions.setdefault(param.parameters[i].session, []).append(i)
    bases = list(sessions.values())
    bases = bases[1:] + bases[:1]
    tool = [i for i, b in enumerate(blocks) if b == "tool"]
    rest = [i for i, b in enumerate(blocks) if b not in ("plane", "point", "base", "tool")]  # joints, then joint errors
    return [(features, False), *((base, True) for base in bases), (tool, False), (rest, False)]


def scale_is_observable(
    jacobian: np.ndarray, residual: np.ndarray, direction: np.ndarray, tolerance: float = RANK_TOLERANCE
) -> bool:
    """Whether the measurements can tell the overall scale of the model.

    ``direction`` scales every length. If scaling changes the predictions
    only by scaling the residuals themselves (plane contacts: each distance
    to its plane grows by the same factor), the data holds no length: the
    cost is then lowest with the arm shrunk to nothing, and the scale must be
    fixed, not fitted. Decided on unit-norm columns, like the rank: the
    scaled Jacobian's image of the direction, less its part along the
    residual, is below ``tolerance`` of the direction's length.
    """
    norms = np.linalg.norm(jacobian, axis=0)
    return scale_is_observable_image(jacobian @ direction, residual, direction * norms, tolerance)


def scale_is_observable_image(
    image: np.ndarray, residual: np.ndarray, scaled_direction: np.ndarray, tolerance: float = RANK_TOLERANCE
) -> bool:
    """:func:`scale_is_observable` from the Jacobian's image of the direction and the direction times the column norms."""
    if not np.any(scaled_direction):
        return True
    image = image / np.linalg.norm(scaled_direction)
    if np.linalg.norm(residual) > 0:
        along = residual / np.linalg.norm(residual)
        image = image - (image @ along) * along
    return float(np.linalg.norm(image)) > tolerance


def identify(
    jacobian: np.ndarray,
    param: Parametrisation,
    candidates: np.ndarray | None = None,
    tolerance: float = RANK_TOLERANCE,
    gauge: np.ndarray | None = None,
    noise_level: NoiseLevelTest | None = None,
    symmetries: Sequence[np.ndarray] = (),
) -> Identifiability:
    """The identifiable parameters of ``jacobian`` (M x P).

    Args:
        jacobian: Weighted Jacobian of all residuals.
        param: The parametrisation (names and preference order).
        candidates: (P,) mask of parameters allowed to be free (default: all).
        tolerance: Relative rank tolerance on unit-norm columns.
        gauge: A direction the data cannot see that is held fixed instead
            (the overall scale): its parameters then stay identifiable.
        noise_level: If given, joint parameters that the data pins down only
            loosely at its noise level are held too (``weak``).
        symmetries: Directions that leave the cost as it is while turning
            the residual vectors (the arm turned about its first axis against
            fixed points, whose residuals are vectors): the Jacobian maps them
            to residuals times the noise, not to zero, so they are made blind
            before the rank test and their last parameter stays unidentifiable.
    """
    allowed = np.ones(param.size, bool) if candidates is None else np.asarray(candidates, bool)
    norms = np.linalg.norm(jacobian, axis=0)
    scaled = jacobian / np.where(norms > 0, norms, 1.0)
    for direction in symmetries:
        scaled = _blind(scaled, direction * norms)
    if gauge is not None:
        scaled = _with_gauge(scaled, gauge * norms, tolerance)
    small = _gram_root(scaled)
    zero = norms <= 1e-12 * max(norms.max(), 1e-300)
    free = _kept_in_order(small, preference_groups(param), allowed & ~zero, tolerance)
    dependent = [i for i in range(param.size) if allowed[i] and not free[i]]
    merges = partial(_merges, dependent, small, free.copy(), param.names)
    weak: tuple[WeakParameter, ...] = ()
    if noise_level is not None:
        free, weak = noise_level.apply(small, norms, free, param)
    result = Identifiability(free, param.names, weak, unidentifiable_of=merges)
    # `small` has the Gram matrix of `scaled`, hence the same singular values on any column subset.
    return replace(result, singular_values_of=partial(_singular_values, small[:, result.identified]))


def _gram_root(scaled: np.ndarray) -> np.ndarray:
    """A matrix of at most P rows with the Gram matrix of the (M, P) ``scaled``: its QR's triangular factor
    when tall (the same column relations, norms and singular values), else ``scaled`` itself."""
    return np.linalg.qr(scaled, mode="r") if scaled.shape[0] > scaled.shape[1] else scaled


def _kept_in_order(small: np.ndarray, groups, allowed: np.ndarray, tolerance: float) -> np.ndarray:
    """(P,) the columns of ``small`` kept in preference order: each farther than ``tolerance`` from the span of
    those kept before it (Gram-Schmidt, twice for orthogonality in floating point; within a pivoting group the
    farthest first)."""
    free = np.zeros(small.shape[1], bool)
    basis = np.empty((small.shape[1], small.shape[0]))  # orthonormal rows, the first `kept` of them filled
    kept = 0
    for group, pivot in groups:
        waiting = [i for i in group if allowed[i]]
        while waiting:
            done = basis[:kept]
            if pivot:  # every waiting column judged, the farthest kept
                columns = small[:, waiting]
                for _ in range(2):
                    columns = columns - done.T @ (done @ columns)
                lengths = np.sqrt(np.einsum("ij,ij->j", columns, columns))
                k = int(np.argmax(lengths))
                column, length = columns[:, k], lengths[k]
            else:  # in preference order only the next column is judged: the others when their turn comes
                k, column = 0, small[:, waiting[0]]
                for _ in range(2):
                    column = column - (done @ column) @ done
                length = math.sqrt(column @ column)
            i = waiting.pop(k)
            if length > tolerance:
                basis[kept] = column / length
                kept += 1
                free[i] = True
    return free


def _singular_values(columns: np.ndarray) -> np.ndarray:
    return np.linalg.svd(columns, compute_uv=False) if columns.size else np.zeros(0)


def _blind(scaled: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Unit-column Jacobian with the residual-space image of ``direction`` removed (rounding-level images kept)."""
    d = direction / np.linalg.norm(direction)
    image = scaled @ d
    if np.linalg.norm(image) < 1e-10:  # an exact symmetry already: nothing to remove
        return scaled
    image = image / np.linalg.norm(image)
    return scaled - np.outer(image, image @ scaled)


def _with_gauge(scaled: np.ndarray, direction: np.ndarray, tolerance: float) -> np.ndarray:
    """Unit-column Jacobian blind to ``direction`` and with that direction fixed by one row.

    The residual-space image of the direction is removed (every exact
    redundancy of the data is kept), and the fixing row is the direction
    less its part in the data's null space, so that it decides only the
    gauge and breaks no other redundancy.
    """
    d = direction / np.linalg.norm(direction)
    image = scaled @ d
    if np.linalg.norm(image) > 0:
        image = image / np.linalg.norm(image)
        blind = scaled - np.outer(image, image @ scaled)
    else:
        blind = scaled
    s, vt = right_singular(scaled, full=True)
    rank = int(np.sum(s > tolerance * s[0])) if s.size else 0
    null = vt[rank:]
    row = d - null.T @ (null @ d)
    return np.vstack([blind, row[None, :] / np.linalg.norm(row)])


def right_singular(matrix: np.ndarray, full: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Singular values and right singular vectors ``V^T`` of an (M, P) matrix (``full``: all P of them).

    A tall matrix goes through the triangular factor of its QR decomposition:
    the same values and vectors, at half the cost of an SVD that forms the
    M x P left factor.
    """
    if matrix.shape[0] > matrix.shape[1]:
        matrix = np.linalg.qr(matrix, mode="r")
    _, s, vt = np.linalg.svd(matrix, full_matrices=full)
    return s, vt


def _merges(dependent: list[int], small: np.ndarray, free: np.ndarray,
            names: tuple[str, ...]) -> tuple[Unidentifiable, ...]:
    """What each dependent column is a combination of (one least-squares solve for all of them)."""
    if not dependent:
        return ()
    if not free.any():
        return tuple(Unidentifiable(names[i], ()) for i in dependent)
    kept = np.flatnonzero(free)
    coefficients = np.linalg.lstsq(small[:, free], small[:, dependent], rcond=None)[0]
    out = []
    for column, i in enumerate(dependent):
        strength = np.abs(coefficients[:, column])
        if np.linalg.norm(small[:, i]) == 0 or not strength.max() > 0:
            out.append(Unidentifiable(names[i], ()))
            continue
        order = [j for j in np.argsort(-strength) if strength[j] > 0.05 * strength.max()][:6]
        out.append(Unidentifiable(names[i], tuple(names[kept[j]] for j in order)))
    return tuple(out)
