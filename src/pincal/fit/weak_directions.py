r"""What the data cannot pin down at its noise level.

Exact rank (:mod:`pincal.fit.identifiability`) finds parameters that no data
could separate. Real data adds a second kind: parameters the configurations
separate only in principle, because a joint barely moved (a torso axis left
still) or the rows are too few or too alike. Along such directions the cost
is nearly flat: an unregularised estimate wanders by centimetres, and the
solver crawls.

A direction of the joint parameters is *weak* when the data pins it down
less well than the tolerances do: its standard deviation from the data alone
(weighted Jacobian, noise as estimated, base and tool marginalised) exceeds
its standard deviation under the reference tolerances (a
:class:`~pincal.fit.prior.Prior`: by default 5 mm, 10 mrad, 50 mrad per joint
parameter). In the scaled coordinates of the tolerances these are the
generalised eigen-directions of ``G v = lambda H v`` (``H``: data
information, ``G``: the tolerances' information) with ``lambda > 1``. The
joint parameter carrying most of the worst such direction is named, and the
test repeats without it. With a prior in the fit the weak parameters are left
to it (their estimate stays near nominal and their uncertainty is the
prior's, not an invented precision); without one they are held at nominal.
"""

from __future__ import annotations

import numpy as np

from pincal.records import dataclass
from pincal.model.parametrisation import Parametrisation

#: A joint whose readings span less than this [rad, or a tenth of it in m for slides] does not move in the data.
STILL_RANGE = 0.01
#: Over less than this range [rad] a joint's sine and cosine are nearly a constant and a slope.
HARMONIC_RANGE = 1.0


@dataclass(frozen=True)
class WeakParameter:
    """A joint parameter the data cannot pin down better than the tolerances.

    Attributes:
        name: The parameter.
        ratio: Its direction's standard deviation from the data over the tolerance's (above 1).
        reason: Why, in the user's terms.
    """

    name: str
    ratio: float
    reason: str


@dataclass(frozen=True, eq=False, repr=False)  # arrays: neither compared nor printed
class NoiseLevelTest:
    """The noise-level identifiability test of one calibration problem.

    Attributes:
        tolerances: (P,) reference standard deviation of each joint parameter
            (inf elsewhere) [m] / [rad].
        joint_positions: (N, n) readings of every measured row (to name joints that do not move).
        noise_ratio: True noise over the noise the Jacobian is weighted with (1 when the weights are estimated).
        hold: Remove the weak parameters from the free set (no prior to leave them to).
    """

    tolerances: np.ndarray
    joint_positions: np.ndarray
    noise_ratio: float = 1.0
    hold: bool = False

    def apply(
        self, small: np.ndarray, norms: np.ndarray, free: np.ndarray, param: Parametrisation
    ) -> tuple[np.ndarray, tuple[WeakParameter, ...]]:
        """The free set (without the weak parameters if held) and the weak parameters with their reasons."""
        return self._applied(weak_parameters(small, norms, free, self.tolerances, self.noise_ratio), free, param)

    def apply_covariance(
        self, covariance: np.ndarray, columns: np.ndarray, free: np.ndarray, param: Parametrisation
    ) -> tuple[np.ndarray, tuple[WeakParameter, ...]]:
        """:meth:`apply` from the unit-noise covariance of the free parameters ``columns`` (a marginal one will do:
        the parameters left out must have no tolerance, as marker points have none)."""
        return self._applied(weak_of_covariance(covariance, columns, self.tolerances, self.noise_ratio), free, param)

    def _applied(self, held, free, param):
        weak = tuple(
            WeakParameter(param.names[i], ratio, weakness_reason(param, i, ratio, self.joint_positions))
            for i, ratio in held
        )
        if self.hold:
            free = free.copy()
            free[[i for i, _ in held]] = False
        return free, weak


def weak_parameters(
    small: np.ndarray, norms: np.ndarray, free: np.ndarray, tolerances: np.ndarray, noise_ratio: float = 1.0
) -> list[tuple[int, float]]:
    """Joint parameters whose directions the data pins down less well than ``tolerances``.

    Args:
        small: (k, P) matrix with the Gram matrix of the unit-column weighted Jacobian.
        norms: (P,) column norms of the weighted Jacobian.
        free: (P,) exactly identifiable parameters.
        tolerances: (P,) reference standard deviations (inf: no reference, never weak).
        noise_ratio: True noise over the noise the Jacobian is weighted with.

    Returns:
        (index, ratio of data std to tolerance) of each weak parameter, worst first.
    """
    columns = np.flatnonzero(free)
    if not columns.size:
        return []
    return weak_of_covariance(_unit_noise_covariance(small[:, columns], norms[columns]), columns, tolerances, noise_ratio)


def weak_of_covariance(
    covariance: np.ndarray, columns: np.ndarray, tolerances: np.ndarray, noise_ratio: float = 1.0
) -> list[tuple[int, float]]:
    """:func:`weak_parameters` from the (F, F) unit-noise covariance of the parameters ``columns``.

    Only the parameters with a tolerance can be weak: the search runs on
    their marginal covariance in units of their tolerances (holding one of
    them fixed conditions the others on it, and conditioning commutes with
    marginalising out the rest).
    """
    reference = np.where(np.isfinite(tolerances), 1.0 / tolerances**2, 0.0)
    if not columns.size:
        return []
    root = np.sqrt(reference[columns])
    eligible = np.flatnonzero(root > 0)
    names = columns[eligible]
    scaled = root[eligible, None] * covariance[np.ix_(eligible, eligible)] * root[None, eligible]
    weak: list[tuple[int, float]] = []
    while names.size:
        ratio, share = _worst_direction(scaled)
        ratio *= noise_ratio
        if ratio <= 1.0:
            return weak
        local = int(np.argmax(share))
        weak.append((int(names[local]), float(ratio)))
        scaled = _without(scaled, local)
        names = np.delete(names, local)
    return weak


def _unit_noise_covariance(small: np.ndarray, norms: np.ndarray) -> np.ndarray:
    """(F, F) the parameters' covariance from the data alone at unit noise: ``H^-1`` in parameter units."""
    _, s, vt = np.linalg.svd(small, full_matrices=False)
    basis = (vt.T / s) / norms[:, None]  # B^T H B = I
    return basis @ basis.T


def _without(covariance: np.ndarray, i: int) -> np.ndarray:
    """The covariance with parameter ``i`` held fixed (the Schur complement: its inverse is H without row and column i)."""
    keep = np.delete(np.arange(covariance.shape[0]), i)
    column = covariance[keep, i]
    return covariance[np.ix_(keep, keep)] - np.outer(column, column) / covariance[i, i]


def _worst_direction(scaled: np.ndarray) -> tuple[float, np.ndarray]:
    """Largest data-std over tolerance-std of a direction (unit noise), and each parameter's share of it.

    ``scaled`` is the covariance in units of the tolerances, ``sqrt(G) H^-1 sqrt(G)``
    (``G = diag(root^2)`` the tolerances' information): the directions
    maximising ``x^T G x / x^T H x`` are its eigenvectors, with
    ``y = sqrt(G) x``, and ``|y|`` is each parameter's part of the direction
    in units of its tolerance.
    """
    values, vectors = np.linalg.eigh(scaled)
    return float(np.sqrt(max(values[-1], 0.0))), np.abs(vectors[:, -1])


def weakness_reason(param: Parametrisation, index: int, ratio: float, joint_positions: np.ndarray) -> str:
    """Why parameter ``index`` is weak, in the user's terms: a joint that does not move, or too little data."""
    chain = param.robot.chain
    parameter = param.parameters[index]
    k = next(i for i, j in enumerate(chain) if j.name == parameter.joint)
    spans = np.ptp(joint_positions, axis=0) if len(joint_positions) else np.zeros(len(chain))
    if parameter.block == "error":
        return _joint_error_reason(param, parameter, k, ratio, spans)
    involved = [k] if parameter.kind == "offset" else [k - 1, k] if k > 0 else [k]
    still = [j for j, joint in enumerate(chain) if spans[j] < STILL_RANGE * (0.1 if joint.prismatic else 1.0)]
    for j in involved:
        if j in still:
            unit = "m" if chain[j].prismatic else "rad"
            whom = "the base" if j == 0 else "those of the links next to it"
            return f"{chain[j].name} moves only {spans[j]:.2g} {unit} in the data: its parameters cannot be told from {whom}"
    because = f" ({', '.join(chain[j].name for j in still)} barely moves in the data)" if still else ""
    return (f"the data pin it down only to {ratio:.2g} times its tolerance{because}: more varied configurations "
            "would identify it")


def _joint_error_reason(param: Parametrisation, parameter, k: int, ratio: float, spans: np.ndarray) -> str:
    """Why a joint error weight is weak: its joint hardly moves (the term merges with the offset), or too little data."""
    joint = param.robot.chain[k].name
    if spans[k] < STILL_RANGE:
        return (f"{joint} moves only {spans[k]:.2g} rad in the data: its joint error terms merge with its encoder "
                f"offset {joint}.offset")
    if parameter.kind.startswith("harmonic") and spans[k] < HARMONIC_RANGE:
        return (f"{joint} moves over only {spans[k]:.2g} rad in the data: its sine and cosine are nearly a constant "
                f"and a slope there, and the constant merges with its encoder offset {joint}.offset")
    return (f"the data pin it down only to {ratio:.2g} times its tolerance: configurations that move {joint} "
            "over a wider range would identify it")
