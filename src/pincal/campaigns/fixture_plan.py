"""Planning a fixture session: configurations that seat the tool ball in given sockets, chosen to identify best.

The fixture is put somewhere (its sockets' places known roughly, in the
URDF root frame) and the ball on the tool (its centre roughly known, in the
tool frame). Candidates come from inverse kinematics on the nominal robot
from random starts (each start turns the tool another way in the socket),
inside the joint limits and free of self-collision; N of them are chosen as
:mod:`pincal.campaigns.planning` chooses, on the Jacobian rows of
:class:`~pincal.measurements.FixedPoints`, with the sockets' distances
counted as known (they fix the scale).
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from pincal.errors import PincalError
from pincal.fit.gauge import first_axis_turn
from pincal.fit.identifiability import identify
from pincal.measurements import FixedPoints, PointDistance
from pincal.model.parametrisation import parametrise
from pincal.campaigns.planning import CRITERIA, Plan, _exchange, _greedy
from pincal.model.reach import reach
from pincal.model.robot import Robot
from pincal.fit.uncertainty import ObservabilityIndices


def plan_fixture(
    robot: Robot,
    n_poses: int,
    sockets: dict[str, np.ndarray],
    tool_point: np.ndarray,
    n_candidates: int = 600,
    criterion: str = "O1",
    noise: float = 20e-6,
    seed: int = 0,
    margin: float = 0.05,
    collision=None,
) -> tuple[Plan, tuple[str, ...]]:
    """Choose ``n_poses`` configurations that seat the tool ball in ``sockets``, and the socket of each.

    Args:
        robot: The robot.
        n_poses: Configurations to choose.
        sockets: Socket name -> (3,) its centre in the URDF root frame [m].
        tool_point: (3,) the ball's centre in the tool frame [m].
        n_candidates: Candidates sought (shared among the sockets).
        criterion: ``"O1"`` (D-optimal) to ``"O5"``.
        noise: The ball's seating noise per coordinate [m] (for the predicted accuracy).
        seed: Seed of the inverse kinematics' random starts.
        margin: Fraction of each joint range the starts keep free at both ends.
        collision: A :class:`pincal.model.collision.SelfCollision` to reject colliding candidates.
    """
    if criterion not in CRITERIA:
        raise PincalError(f"unknown criterion '{criterion}': use one of {', '.join(CRITERIA)}")
    if not sockets:
        raise PincalError("a fixture plan needs at least one socket (--socket NAME,X,Y,Z)")
    rng = np.random.default_rng(seed)
    names = tuple(sorted(sockets))
    candidates, labels = _candidates(robot, sockets, tool_point, n_candidates, rng, margin, collision)
    param = parametrise(robot, 1, "points", (), 0, names)
    phi = param.nominal.copy()
    phi[param.tool_slice] = tool_point
    for k, name in enumerate(names):
        phi[param.point_slice.start + 3 * k : param.point_slice.start + 3 * k + 3] = sockets[name]
    _, jacobian = FixedPoints(candidates, labels, noise).linearize(param, phi)
    known = [PointDistance(a, b, float(np.linalg.norm(sockets[a] - sockets[b])))  # a fixture's certified distances
             for a, b in combinations(names, 2)]
    known_rows = np.vstack([k.linearize(param, phi)[1] for k in known]) if known else np.zeros((0, param.size))
    turn = first_axis_turn(param, np.ones(param.size, bool))
    free = identify(np.vstack([jacobian, known_rows]), param, symmetries=() if turn is None else (turn,)).free
    free &= np.array([p.block != "base" for p in param.parameters])  # the fixture's frame is the gauge
    n, f = len(candidates), int(free.sum())
    if n_poses * 3 + len(known) <= f:
        raise PincalError(f"{n_poses} configurations give {3 * n_poses} residuals for {f} identifiable parameters: "
                          "plan more configurations")
    if n_poses > n:
        raise PincalError(f"only {n} candidates seat the ball in the sockets; ask for fewer configurations")
    scale = np.sqrt(n) / np.linalg.norm(jacobian[:, free], axis=0)
    blocks = (jacobian[:, free] * scale).reshape(n, 3, f)
    known_scaled = known_rows[:, free] * scale
    order = _greedy(blocks, n_poses, criterion, known_scaled)
    chosen = _exchange(blocks, list(order), criterion, known=known_scaled)
    ranked = [chosen[i] for i in _greedy(blocks[chosen], len(chosen), criterion, known_scaled)]  # the best first
    predict = _predictor(robot, param, phi, free, scale, seed)
    curve = _curve(blocks[ranked], known_scaled, predict)
    information = np.vstack([known_scaled, blocks[ranked].reshape(-1, f)])
    plan = Plan(
        joint_positions=candidates[ranked],
        criterion=criterion,
        indices=ObservabilityIndices.from_singular_values(np.linalg.svd(information, compute_uv=False), len(ranked)),
        predicted_accuracy=curve[-1][1],
        curve=curve,
        identifiable=f,
        candidates=n,
    )
    return plan, tuple(labels[i] for i in ranked)


def _curve(ranked_blocks: np.ndarray, known: np.ndarray, predict, points: int = 8) -> tuple[tuple[int, float], ...]:
    """Predicted accuracy of the first k ranked configurations, from the first k that identifies everything."""
    n, size = len(ranked_blocks), ranked_blocks.shape[2]
    rows = [np.vstack([known, ranked_blocks[:k].reshape(-1, size)]) for k in range(1, n + 1)]
    start = next((k + 1 for k in range(n) if np.linalg.matrix_rank(rows[k]) == size), None)
    if start is None:
        raise PincalError(f"the {n} chosen configurations do not identify all {size} parameters: plan more of them")
    counts = sorted({int(round(c)) for c in np.geomspace(start, n, points)} | {n})
    return tuple((k, predict(rows[k - 1])) for k in counts)


def _candidates(robot, sockets, tool_point, count, rng, margin, collision, tries: int = 20):
    """Configurations seating the ball in each socket (about ``count`` in all), and each one's socket."""
    rows, labels = [], []
    model = robot.chain_model
    per_socket = max(1, count // len(sockets))
    for name, place in sorted(sockets.items()):
        found = 0
        for _ in range(tries * per_socket):
            start = robot.random_joint_positions(1, rng, margin)[0]
            q = reach(robot, model, tool_point, place, start)
            if q is None or (collision is not None and not collision.is_free(q[None])[0]):
                continue
            rows.append(q)
            labels.append(name)
            found += 1
            if found == per_socket:
                break
        if not found:
            raise PincalError(f"socket {name} at {np.round(place, 4).tolist()} m: no configuration inside the joint "
                              "limits seats the ball there (out of reach?)")
    return np.array(rows), tuple(labels)


def _predictor(robot, param, phi, free, scale, seed):
    """Predicted RMS 3D accuracy of the calibrated tool ball over random configurations, for a set of rows.

    The rows are weighted by their noise already: their information is the inverse covariance.
    """
    from pincal.measurements import unmeasured_points

    test = robot.random_joint_positions(300, np.random.default_rng(seed + 1), 0.05)
    _, jacobian = unmeasured_points(test, 1).linearize(param, phi)
    rows = (jacobian[:, free] * scale).reshape(len(test), 3, -1)  # the ball in the root frame: geometry only

    def predict(information_rows: np.ndarray) -> float:
        covariance = np.linalg.inv(information_rows.T @ information_rows)
        variance = np.einsum("nri,ij,nrj->n", rows, covariance, rows)
        return float(np.sqrt(np.mean(np.maximum(variance, 0.0))))

    return predict
