r"""What the data cannot pin down at its noise level.

Exact rank (:mod:`pincal.identifiability`) finds parameters that no data
could separate. Real data adds a second kind: parameters the configurations
separate only in principle, because a joint barely moved (a torso axis left
still) or the rows are too few or too alike. Along such directions the cost
is nearly flat: an unregularised estimate wanders by centimetres, and the
solver crawls.

A direction of the joint parameters is *weak* when the data pins it down
less well than the tolerances do: its standard deviation from the data alone
(weighted Jacobian, noise as estimated, base and tool marginalised) exceeds
its standard deviation under the reference tolerances (a
:class:`~pincal.prior.Prior`: by default 5 mm, 10 mrad, 50 mrad per joint
parameter). In the scaled coordinates of the tolerances these are the
generalised eigen-directions of ``G v = lambda H v`` (``H``: data
information, ``G``: the tolerances' information) with ``lambda > 1``. The
joint parameter carrying most of the worst such direction is named, and the
test repeats without it. With a prior in the fit the weak parameters are left
to it (their estimate stays near nominal and their uncertainty is the
prior's, not an invented precision); without one they are held at nominal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pincal.parametrisation import Parametrisation

#: A joint whose readings span less than this [rad, or a tenth of it in m for slides] does not move in the data.
STILL_RANGE = 0.01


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
        held = weak_parameters(small, norms, free, self.tolerances, self.noise_ratio)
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
    reference = np.where(np.isfinite(tolerances), 1.0 / tolerances**2, 0.0)
    free = free.copy()
    weak: list[tuple[int, float]] = []
    while True:
        columns = np.flatnonzero(free)
        eligible = reference[columns] > 0
        if not eligible.any():
            return weak
        ratio, direction = _worst_direction(small[:, columns], norms[columns], reference[columns])
        ratio *= noise_ratio
        if ratio <= 1.0:
            return weak
        share = np.abs(direction) * np.sqrt(reference[columns])  # in units of each tolerance
        worst = columns[int(np.argmax(share))]
        free[worst] = False
        weak.append((int(worst), float(ratio)))


def _worst_direction(small: np.ndarray, norms: np.ndarray, reference: np.ndarray) -> tuple[float, np.ndarray]:
    """Largest data-std over tolerance-std of a direction (unit noise), and that direction (parameter units)."""
    _, s, vt = np.linalg.svd(small, full_matrices=False)
    # B^T H B = I for B = diag(1/norms) V diag(1/s): the eigenvalues of B^T G B are the variance ratios.
    basis = (vt.T / s) / norms[:, None]
    values, vectors = np.linalg.eigh((basis.T * reference) @ basis)
    return float(np.sqrt(max(values[-1], 0.0))), basis @ vectors[:, -1]


def weakness_reason(param: Parametrisation, index: int, ratio: float, joint_positions: np.ndarray) -> str:
    """Why parameter ``index`` is weak, in the user's terms: a joint that does not move, or too little data."""
    chain = param.robot.chain
    parameter = param.parameters[index]
    k = next(i for i, j in enumerate(chain) if j.name == parameter.joint)
    spans = np.ptp(joint_positions, axis=0) if len(joint_positions) else np.zeros(len(chain))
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
