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

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pincal.errors import PincalError
from pincal.identifiability import identify
from pincal.measurements import unmeasured
from pincal.parametrisation import Parametrisation, parametrise
from pincal.robot import Robot
from pincal.uncertainty import ObservabilityIndices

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
        curve: (count, predicted accuracy [m]) along the greedy order, to
            decide how many configurations to measure.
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
        collision: A :class:`pincal.collision.SelfCollision` to reject colliding candidates.
        workspace: Where the marker must be (box, floor, cone of view).
    """
    if criterion not in CRITERIA:
        raise PincalError(f"unknown criterion '{criterion}': use one of {', '.join(CRITERIA)}")
    if n_poses < 1 or n_candidates < n_poses:
        raise PincalError(f"need 1 <= --n <= --candidates, not {n_poses} and {n_candidates}")
    rng = np.random.default_rng(seed)
    param, phi = _nominal_problem(robot, measure, n_markers, rng)
    candidates = _candidates(robot, param, phi, n_candidates, rng, margin, collision, workspace)
    blocks, free, scale = _scaled_blocks(param, phi, candidates, measure)
    if n_poses * blocks.shape[1] <= int(free.sum()):
        raise PincalError(
            f"{n_poses} configurations give {n_poses * blocks.shape[1]} residuals for {int(free.sum())} "
            "identifiable parameters: plan more configurations"
        )
    order = _greedy(blocks, n_poses, criterion)
    chosen = _exchange(blocks, list(order), criterion)
    test = robot.random_joint_positions(500, np.random.default_rng(seed + 1), margin)
    predictor = _Predictor(param, phi, free, scale, test, noise, measure)
    curve = tuple((k, predictor(blocks[order[:k]])) for k in _curve_counts(n_poses, int(free.sum()), blocks.shape[1]))
    information = blocks[chosen].reshape(-1, blocks.shape[2])
    return Plan(
        joint_positions=candidates[chosen],
        criterion=criterion,
        indices=ObservabilityIndices.from_singular_values(np.linalg.svd(information, compute_uv=False), len(chosen)),
        predicted_accuracy=predictor(blocks[chosen]),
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


def _candidates(robot, param, phi, n, rng, margin, collision, workspace) -> np.ndarray:
    """(n, joints) candidates inside the limits, the workspace and free of self-collision."""
    from pincal.result import predict_points

    found = []
    for _ in range(50):
        draw = robot.random_joint_positions(2 * n, rng, margin)
        draw = draw[workspace.contains(predict_points(param, phi, draw)[:, 0])]
        if collision is not None:
            draw = draw[collision.is_free(draw)]
        found.extend(draw)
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

    ``known``: rows that every choice has (known distances of a fixture), (R, free).
    """
    size = blocks.shape[2]
    known = np.zeros((0, size)) if known is None else known
    information = 1e-6 * np.eye(size) + known.T @ known  # regularised until the set has full rank
    chosen: list[int] = []
    available = np.ones(len(blocks), bool)
    for _ in range(count):
        gains = _gains(blocks, information, criterion, chosen, known)
        gains[~available] = -np.inf
        best = int(np.argmax(gains))
        chosen.append(best)
        available[best] = False
        information = information + blocks[best].T @ blocks[best]
    return np.array(chosen)


def _gains(blocks: np.ndarray, information: np.ndarray, criterion: str, chosen: list[int], known=None) -> np.ndarray:
    """Value of adding each candidate: log det gain for O1, the index itself otherwise."""
    if criterion == "O1":
        inverse = np.linalg.inv(information)
        small = np.eye(blocks.shape[1]) + np.einsum("nri,ij,nsj->nrs", blocks, inverse, blocks)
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


def _exchange(blocks: np.ndarray, chosen: list[int], criterion: str, passes: int = 5, known=None) -> list[int]:
    """Swap chosen configurations for candidates while the criterion improves (DETMAX-style)."""
    known = np.zeros((0, blocks.shape[2])) if known is None else known
    current = _index(np.vstack([known, blocks[chosen].reshape(-1, blocks.shape[2])]), criterion)
    for _ in range(passes):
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
        covariance = self.noise**2 * np.linalg.pinv(information.T @ information)
        variance = np.einsum("nri,ij,nrj->n", self.rows, covariance, self.rows)
        return float(np.sqrt(np.mean(np.maximum(variance, 0.0))))


def _curve_counts(n_poses: int, n_free: int, rows: int) -> list[int]:
    start = n_free // rows + 1
    counts = sorted({int(round(c)) for c in np.geomspace(start, n_poses, 8)} | {n_poses})
    return [c for c in counts if c >= start]
