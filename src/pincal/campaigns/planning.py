"""Pose planning: the configurations that identify the parameters best.

Candidates are drawn inside the joint limits (with a margin), free of
self-collision and inside the instrument's view; each gives Jacobian rows
on the nominal model. From them N configurations are chosen to maximise an
observability index of the identifiable parameters (unit-norm columns, the
scaling of the candidates' full Jacobian):

- O1 (D-optimality, the default): greedy by rank-3 (or 6) updates of
  ``log det(J^T J)``, then improved by exchange (DETMAX-style: swap a chosen
  configuration for the candidate that raises the determinant most, until
  no swap helps);
- O2 to O5: greedy on the index itself, then the same exchange.

The accuracy the calibration can then reach is predicted by propagating the
noise through ``(J^T J)^-1`` to the tool point over random configurations.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.errors import PincalError
from pincal.fit.identifiability import identify
from pincal.measurements import unmeasured
from pincal.model.parametrisation import Parametrisation, parametrise
from pincal.model.robot import Robot
from pincal.fit.uncertainty import ObservabilityIndices

CRITERIA = ("O1", "O2", "O3", "O4", "O5")


@dataclass(frozen=True)
class Workspace:
    """Where the instrument can measure, in the URDF root frame (the instrument's frame assumed there).

    Attributes:
        box_min: Lower corner of a box the marker must stay in [m], or None.
        box_max: Upper corner [m], or None.
        floor: Lowest height (root z) the marker may reach [m], or None.
        cone_apex: Apex of a cone of view (the instrument's position) [m], or None.
        cone_axis: Its axis (unit vector).
        cone_angle: Its half angle [rad].
    """

    box_min: np.ndarray | None = None
    box_max: np.ndarray | None = None
    floor: float | None = None
    cone_apex: np.ndarray | None = None
    cone_axis: np.ndarray | None = None
    cone_angle: float = np.pi / 4

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(N,) True for marker points (N, 3) [m] inside every constraint given."""
        inside = np.ones(points.shape[0], bool)
        if self.box_min is not None:
            inside &= np.all(points >= self.box_min, axis=1) & np.all(points <= self.box_max, axis=1)
        if self.floor is not None:
            inside &= points[:, 2] >= self.floor
        if self.cone_apex is not None:
            rays = points - self.cone_apex
            cosine = rays @ self.cone_axis / np.maximum(np.linalg.norm(rays, axis=1), 1e-12)
            inside &= cosine >= np.cos(self.cone_angle)
        return inside


@dataclass(frozen=True)
class Plan:
    """Chosen configurations and what they promise.

    Attributes:
        joint_positions: (N, n) the chosen readings, in chain order.
        criterion: The index maximised (``"O1"``...).
        indices: O1 to O5 of the chosen set.
        predicted_accuracy: RMS over random configurations of the predicted
            3D standard deviation of the calibrated tool point [m].
        curve: (count, predicted accuracy [m]) for the first ``count`` of the
            chosen configurations, in the order the greedy choice ranks them,
            from the first count that identifies every parameter; its last
            entry is the whole set (``predicted_accuracy``). Each count holds
            the previous ones, so the curve never rises.
        identifiable: Number of identifiable parameters.
        candidates: Number of candidates the choice was made from.
    """

    joint_positions: np.ndarray
    criterion: str
    indices: ObservabilityIndices
    predicted_accuracy: float
    curve: tuple[tuple[int, float], ...]
    identifiable: int
    candidates: int


def plan(
    robot: Robot,
    n_poses: int,
    n_candidates: int = 5000,
    criterion: str = "O1",
    measure: str = "position",
    n_markers: int = 1,
    noise: float = 20e-6,
    seed: int = 0,
    margin: float = 0.05,
    collision=None,
    workspace: Workspace = Workspace(),
    progress: Callable[[str], None] | None = None,
) -> Plan:
    """Choose ``n_poses`` configurations that identify the parameters best.

    Args:
        robot: The robot.
        n_poses: Number of configurations to choose.
        n_candidates: Number of candidates drawn.
        criterion: ``"O1"`` (D-optimal) to ``"O5"``.
        measure: ``"position"`` (marker points) or ``"pose"``.
        n_markers: Markers on the tool (position).
        noise: Instrument noise per coordinate [m] (for the predicted accuracy).
        seed: Seed of the candidates and of the generic marker points.
        margin: Fraction of each joint range kept free at both ends.
        collision: A :class:`pincal.model.collision.SelfCollision` to reject colliding candidates.
        workspace: Where the marker must be (box, floor, cone of view).
        progress: Called with a line of text at each step of a long run.
    """
    say = progress or (lambda text: None)
    if criterion not in CRITERIA:
        raise PincalError(f"unknown criterion '{criterion}': use one of {', '.join(CRITERIA)}")
    if n_poses < 1 or n_candidates < n_poses:
        raise PincalError(f"need 1 <= --n <= --candidates, not {n_poses} and {n_candidates}")
    rng = np.random.default_rng(seed)
    param, phi = _nominal_problem(robot, measure, n_markers, rng)
    candidates = _candidates(robot, param, phi, n_candidates, rng, margin, collision, workspace, say)
    blocks, free, scale = _scaled_blocks(param, phi, candidates, measure)
    if n_poses * blocks.shape[1] <= int(free.sum()):
        raise PincalError(
            f"{n_poses} configurations give {n_poses * blocks.shape[1]} residuals for {int(free.sum())} "
            "identifiable parameters: plan more configurations"
        )
    say(f"choosing {n_poses} of {len(candidates)} candidates by {criterion} ({int(free.sum())} parameters)")
    order = _greedy(blocks, n_poses, criterion)
    chosen = _exchange(blocks, list(order), criterion, say=say)
    ranked = [chosen[i] for i in _greedy(blocks[chosen], len(chosen), criterion)]  # the best first
    test = robot.random_joint_positions(500, np.random.default_rng(seed + 1), margin)
    predictor = _Predictor(param, phi, free, scale, test, noise, measure)
    curve = _curve(blocks[ranked], predictor)
    information = blocks[ranked].reshape(-1, blocks.shape[2])
    return Plan(
        joint_positions=candidates[ranked],
        criterion=criterion,
        indices=ObservabilityIndices.from_singular_values(np.linalg.svd(information, compute_uv=False), len(ranked)),
        predicted_accuracy=curve[-1][1],
        curve=curve,
        identifiable=int(free.sum()),
        candidates=len(candidates),
    )


def _nominal_problem(robot: Robot, measure: str, n_markers: int, rng) -> tuple[Parametrisation, np.ndarray]:
    """The nominal model with the instrument at the root and generic marker points (off every axis)."""
    if measure == "pose":
        param = parametrise(robot, tool="pose")
        tool = pin.SE3(pin.exp3(rng.uniform(-0.5, 0.5, 3)), rng.uniform(-0.05, 0.05, 3))
        return param, param.with_base_and_tool(param.nominal, pin.SE3.Identity(), tool)
    if measure != "position":
        raise PincalError(f"unknown measure '{measure}': use position or pose")
    param = parametrise(robot, n_markers)
    points = rng.uniform(-0.05, 0.05, (n_markers, 3)) + np.array([0.0, 0.0, 0.05])
    return param, param.with_base_and_tool(param.nominal, pin.SE3.Identity(), points)


def _candidates(robot, param, phi, n, rng, margin, collision, workspace, say) -> np.ndarray:
    """(n, joints) candidates inside the limits, the workspace and free of self-collision."""
    from pincal.fit.result import predict_points

    found, drawn = [], 0
    for _ in range(50):
        draw = robot.random_joint_positions(2 * n, rng, margin)
        drawn += len(draw)
        draw = draw[workspace.contains(predict_points(param, phi, draw)[:, 0])]
        if collision is not None:
            draw = draw[collision.is_free(draw)]
        found.extend(draw)
        say(f"candidates: {min(len(found), n)} of {n} found ({drawn} drawn"
            + (", self-collision checked)" if collision is not None else ")"))
        if len(found) >= n:
            return np.array(found[:n])
    if not found:
        raise PincalError("no candidate configuration satisfies the workspace constraints")
    return np.array(found)


def _scaled_blocks(param, phi, candidates, measure):
    """(N, rows per configuration, free) unit-column-scaled Jacobian blocks, the free mask and the scale."""
    n = len(candidates)
    _, jacobian = unmeasured(measure, candidates, param.n_markers).linearize(param, phi)
    free = identify(jacobian, param).free
    jacobian = jacobian[:, free]
    scale = 1.0 / np.linalg.norm(jacobian, axis=0) * np.sqrt(n)  # unit columns for the candidate mean
    return (jacobian * scale).reshape(n, -1, int(free.sum())), free, scale


def _greedy(blocks: np.ndarray, count: int, criterion: str, known: np.ndarray | None = None) -> np.ndarray:
    """Candidate indices, chosen one at a time for the largest gain of the criterion.

    ``known``: rows that every choice has (a fixture's known distances), (R, free).
    """
    size = blocks.shape[2]
    known = np.zeros((0, size)) if known is None else known
    regularisation = 1e-6 * np.eye(size)  # until the set has full rank
    information = known.T @ known
    chosen: list[int] = []
    available = np.ones(len(blocks), bool)
    for _ in range(count):
        # O2-O5 are -inf for every candidate while the set is singular: grow it by O1 until it is not.
        full = np.linalg.matrix_rank(information) == size
        gains = _gains(blocks, information + regularisation, criterion if full else "O1", chosen, known)
        gains[~available] = -np.inf
        best = int(np.argmax(gains))
        chosen.append(best)
        available[best] = False
        information = information + blocks[best].T @ blocks[best]
    return np.array(chosen)


def _gains(blocks: np.ndarray, information: np.ndarray, criterion: str, chosen: list[int], known=None) -> np.ndarray:
    """Value of adding each candidate: log det gain for O1, the index itself otherwise."""
    if criterion == "O1":
        # det(I + B M^-1 B^T) per candidate: two batched products, not one three-operand einsum (which
        # loops over every index at once and made several markers many times slower than one).
        projected = blocks @ np.linalg.inv(information)
        small = np.eye(blocks.shape[1]) + projected @ blocks.transpose(0, 2, 1)
        return np.linalg.slogdet(small)[1]
    known = np.zeros((0, blocks.shape[2])) if known is None else known
    base = np.vstack([known] + [blocks[i] for i in chosen])
    return np.array([_index(np.vstack([base, block]), criterion) for block in blocks])


def _index(rows: np.ndarray, criterion: str) -> float:
    s = np.linalg.svd(rows, compute_uv=False)
    if s.size < rows.shape[1] or s[-1] <= 1e-12 * s[0]:
        return -np.inf if criterion != "O1" else float(np.sum(np.log(np.maximum(s, 1e-300))))
    indices = ObservabilityIndices.from_singular_values(s, 1)
    return {"O1": np.sum(np.log(s)), "O2": indices.o2, "O3": indices.o3, "O4": indices.o4, "O5": indices.o5}[criterion]


def _exchange(blocks: np.ndarray, chosen: list[int], criterion: str, passes: int = 5, say=None,
              known: np.ndarray | None = None) -> list[int]:
    """Swap chosen configurations for candidates while the criterion improves (DETMAX-style)."""
    known = np.zeros((0, blocks.shape[2])) if known is None else known
    current = _index(np.vstack([known, blocks[chosen].reshape(-1, blocks.shape[2])]), criterion)
    for number in range(1, passes + 1):
        if say is not None:
            say(f"exchange pass {number} of at most {passes}")
        improved = False
        for slot in range(len(chosen)):
            rest = chosen[:slot] + chosen[slot + 1 :]
            information = sum(blocks[i].T @ blocks[i] for i in rest) + known.T @ known + 1e-12 * np.eye(blocks.shape[2])
            gains = _gains(blocks, information, criterion, rest, known)
            gains[rest] = -np.inf
            best = int(np.argmax(gains))
            candidate = _index(np.vstack([known, blocks[rest + [best]].reshape(-1, blocks.shape[2])]), criterion)
            if best != chosen[slot] and candidate > current + 1e-9 * abs(current):
                chosen[slot], current, improved = best, candidate, True
        if not improved:
            break
    return chosen


class _Predictor:
    """Predicted RMS 3D accuracy of the calibrated tool point (first marker, or the frame origin)."""

    def __init__(self, param, phi, free, scale, test, noise, measure):
        n = len(test)
        _, jacobian = unmeasured(measure, test, param.n_markers).linearize(param, phi)
        self.rows = (jacobian[:, free] * scale).reshape(n, -1, int(free.sum()))[:, :3]
        self.noise = noise

    def __call__(self, chosen_blocks: np.ndarray) -> float:
        information = chosen_blocks.reshape(-1, chosen_blocks.shape[-1])
        covariance = self.noise**2 * np.linalg.inv(information.T @ information)
        variance = np.einsum("nri,nri->n", self.rows @ covariance, self.rows)
        return float(np.sqrt(np.mean(np.maximum(variance, 0.0))))


def _curve(ranked_blocks: np.ndarray, predictor: _Predictor, points: int = 8) -> tuple[tuple[int, float], ...]:
    """Predicted accuracy of the first k ranked configurations, for k from the first that identifies everything.

    Counts whose information matrix is singular (some parameter not yet
    identified) are left out: a pseudo-inverse there would ignore the
    unseen directions and predict too well.
    """
    n, size = len(ranked_blocks), ranked_blocks.shape[2]
    information = np.cumsum(np.einsum("nri,nrj->nij", ranked_blocks, ranked_blocks), axis=0)
    start = next((k + 1 for k in range(n) if np.linalg.matrix_rank(information[k]) == size), None)
    if start is None:
        raise PincalError(f"the {n} chosen configurations do not identify all {size} parameters: plan more of them")
    counts = sorted({int(round(c)) for c in np.geomspace(start, n, points)} | {n})
    return tuple((k, predictor(ranked_blocks[:k])) for k in counts)
