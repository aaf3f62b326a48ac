"""Closed-form start for the base placement and the marker points.

The measurement frame can be anywhere: before any linearisation, the base
(URDF root in the measurement frame) and each marker's point in the tool
frame are found by alternating two exact steps on the nominal kinematics:
Kabsch registration of predicted on measured points (base given points),
and linear least squares for the points (points given base).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from collections.abc import Sequence

from pincal.records import dataclass
from pincal.errors import DataError, IdentifiabilityError
from pincal.model.kinematics import chain_state
from pincal.reuse import Memo, content_key
from pincal.model.parametrisation import Parametrisation
from pincal.transforms import se3


def register_base_and_tool(
    tool_rotations: np.ndarray,
    tool_translations: np.ndarray,
    measured: np.ndarray,
    iterations: int = 200,
    tolerance: float = 1e-8,
) -> tuple[pin.SE3, np.ndarray]:
    """Base placement and marker points that best fit the measured points.

    Args:
        tool_rotations: (N, 3, 3) tool frame orientation in the root frame.
        tool_translations: (N, 3) tool frame origin in the root frame [m].
        measured: (N, K, 3) measured points in the measurement frame [m], NaN if unseen.

    The alternation stops once an iteration lowers the cost by less than
    ``tolerance`` of it: this is a start for the base-and-tool stage's
    Gauss-Newton steps, which take it the rest of the way (alternating two
    exact steps converges only linearly: the last decades cost most of the
    iterations and move the start by less than a material step).

    Returns:
        The URDF root in the measurement frame, and (K, 3) marker points in
        the tool frame [m].

    Raises:
        IdentifiabilityError: The measured points do not span a plane, so no
            rotation can be registered.
    """
    # The weight and model choices start every fit of a data set here: registered once (pincal.reuse).
    key = (content_key(tool_rotations), content_key(tool_translations), content_key(measured), iterations, tolerance)
    return _REGISTRATIONS.get(key, lambda: _register(tool_rotations, tool_translations, measured, iterations,
                                                     tolerance))


#: The last registrations.
_REGISTRATIONS = Memo(4)


def _register(tool_rotations, tool_translations, measured, iterations, tolerance) -> tuple[pin.SE3, np.ndarray]:
    seen = np.all(np.isfinite(measured), axis=2)
    located = measured[seen]
    if located.shape[0] < 3:
        raise DataError(
            f"too few measurements: {located.shape[0]} measured points cannot place the measurement frame (3 at least)"
        )
    spread = np.linalg.svd(located - located.mean(axis=0), compute_uv=False)
    if spread[1] < 1e-3 * max(spread[0], 1e-12):
        places = len(np.unique(np.round(located / max(spread[0], 1e-12) * 1e6), axis=0))
        if places == 2 and located.shape[0] > places:
            raise IdentifiabilityError(
                f"the {located.shape[0]} measured tool positions are two places repeated (sockets given by "
                "their coordinates?): a fixture's sockets are written as fixed points, a 'point' column naming the "
                "socket and no coordinates, with --point-distance A,B,D for their distance"
            )
        raise IdentifiabilityError(
            "the measured tool positions lie on a line: move more than one joint between rows"
        )
    if measured.shape[1] > _FEW_MARKERS:
        # Many markers: the starts are tried on a few, spread over the cloud, and all of them then follow
        # from that base (each marker's point given the base is closed form), alternated to the end.
        few = np.unique(np.linspace(0, measured.shape[1] - 1, _FEW_MARKERS).round().astype(int))
        base, _ = _register(tool_rotations, tool_translations, measured[:, few], iterations, tolerance)
        start = points_given_base(tool_rotations, tool_translations, measured, seen, base)
        base, points, _ = _alternate_together(tool_rotations, tool_translations, measured, seen, start[None],
                                              iterations, tolerance)[0]
        return base, points
    # Alternating the two exact steps can stall where the marker's guess sits on a joint axis (the arm's
    # motion then looks like fewer joints'): a few starts off the tool origin, the best kept (all of them
    # alternated together, each until it settles).
    best = None
    starts = np.broadcast_to(np.array(_STARTS)[:, None, :], (len(_STARTS), measured.shape[1], 3))
    for fit in _alternate_together(tool_rotations, tool_translations, measured, seen, starts, iterations, tolerance):
        if best is None or fit[2] < best[2] * (1.0 - 1e-9):
            best = fit
        if best[2] <= tolerance * float(np.sum(located**2)):
            break
    base, points, _ = best
    return base, points


#: Above this many markers the starts are tried on this many of them.
_FEW_MARKERS = 32


#: Marker points [m, tool frame] the registration starts from: the tool origin first, then 0.1 m off it.
_STARTS = (np.zeros(3),) + tuple(sign * 0.1 * axis for axis in np.eye(3) for sign in (1.0, -1.0))


def _alternate_together(rotations, translations, measured, seen, starts, iterations, tolerance) -> list:
    """(base, points, cost) of alternating Kabsch and least-squares points from each of the (S, K, 3) ``starts``,
    all at once, each until an iteration lowers its cost by less than ``tolerance`` of it."""
    located = measured[seen]  # (M, 3)
    moments = _Moments.of(rotations, translations, measured, seen)
    points = np.array(starts, dtype=float)
    count = len(points)
    in_root = _in_root_starts(rotations, translations, points, seen)  # (S, M, 3)
    rotation, translation = np.tile(np.eye(3), (count, 1, 1)), np.zeros((count, 3))
    previous, cost = np.full(count, np.inf), np.full(count, np.inf)
    active = np.arange(count)
    for _ in range(iterations):
        rotation[active], translation[active] = _kabsch_rows(in_root[active], moments.located_mean,
                                                             moments.located_centred)
        points[active] = moments.points_given_bases(rotation[active], translation[active])
        in_root[active] = _in_root_starts(rotations, translations, points[active], seen)
        moved = np.matmul(in_root[active], rotation[active].transpose(0, 2, 1))
        moved += translation[active, None] - located
        cost[active] = np.einsum("smi,smi->s", moved, moved)
        settled = previous[active] - cost[active] <= tolerance * np.maximum(cost[active], 1e-30)
        previous[active] = cost[active]
        active = active[~settled]
        if not active.size:
            break
    return [(se3(rotation[k], translation[k]), points[k], float(cost[k])) for k in range(count)]


@dataclass(frozen=True, eq=False, repr=False)  # arrays: neither compared nor printed
class _Moments:
    """Sums over the rows that make each alternation step a few products of 3 x 3 matrices.

    The marker points given a base ``(B, b)`` are the mean over the rows that
    see them of ``R_i^T (B^T (m_ik - b) - t_i)``, which is linear in ``B``
    and ``B^T b``: ``(sum_i R_i^T B^T m_ik - (sum_i R_i^T) B^T b - sum_i R_i^T t_i) / n_k``.

    Attributes:
        located_mean: (3,) mean of the measured points; ``located_centred``: (M, 3) the points less it.
        moved: (K, 3, 3, 3) ``sum_i R_i[b, a] m_ik[c]`` over the rows that see marker k.
        turned: (K, 3, 3) ``sum_i R_i^T``; ``offset``: (K, 3) ``sum_i R_i^T t_i``; ``count``: (K,) the rows.
    """

    located_mean: np.ndarray
    located_centred: np.ndarray
    moved: np.ndarray
    turned: np.ndarray
    offset: np.ndarray
    count: np.ndarray

    @classmethod
    def of(cls, rotations, translations, measured, seen) -> "_Moments":
        located = measured[seen]
        weight = seen.astype(float)
        visible = np.where(seen[:, :, None], measured, 0.0)
        return cls(located.mean(axis=0), located - located.mean(axis=0),
                   np.einsum("nk,nba,nkc->kbac", weight, rotations, visible),
                   np.einsum("nk,nba->kab", weight, rotations),
                   np.einsum("nk,nba,nb->ka", weight, rotations, translations),
                   np.maximum(seen.sum(axis=0), 1).astype(float))

    def points_given_bases(self, base_rotations: np.ndarray, base_translations: np.ndarray) -> np.ndarray:
        """(S, K, 3) :func:`points_given_base` for S bases at once."""
        back = np.einsum("scb,sc->sb", base_rotations, base_translations)  # B^T b
        total = (np.einsum("scb,kbac->ska", base_rotations, self.moved)
                 - np.einsum("kab,sb->ska", self.turned, back) - self.offset)
        return total / self.count[None, :, None]


def _kabsch_rows(sources: np.ndarray, target_mean: np.ndarray,
                 target_centred: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`~pincal.transforms.kabsch` of (S, M, 3) sources on one target, given centred: (S, 3, 3) and (S, 3)."""
    cs = sources.mean(axis=1)
    h = np.matmul((sources - cs[:, None]).transpose(0, 2, 1), target_centred)
    u, _, vt = np.linalg.svd(h)
    v, ut = vt.transpose(0, 2, 1), u.transpose(0, 2, 1)
    d = np.sign(np.linalg.det(np.matmul(v, ut)))
    v[:, :, 2] *= np.where(d == 0.0, 1.0, d)[:, None]
    rotation = np.matmul(v, ut)
    return rotation, target_mean - np.einsum("sij,sj->si", rotation, cs)


def _in_root_starts(rotations, translations, points, seen) -> np.ndarray:
    """(S, M, 3) the seen marker points of S sets of (K, 3) points in the root frame: ``R_i p_k + t_i``.

    One matrix product for every start, marker and row: (S K, 3) points times the (N 3, 3) stacked rotations.
    """
    count, markers, rows = len(points), points.shape[1], len(rotations)
    turned = (points.reshape(count * markers, 3) @ rotations.reshape(rows * 3, 3).T).reshape(count, markers, rows, 3)
    return (turned.transpose(0, 2, 1, 3) + translations[None, :, None, :])[:, seen]


def initial_parameters(param: Parametrisation, models: Sequence) -> tuple[Parametrisation, np.ndarray]:
    """Nominal geometry with a closed-form base, tool and planes for these measurements.

    Measured points (marker positions, pose origins) register the base and
    the marker points; pose orientations then give the measured frame's
    orientation as the rotation mean of ``(B T_i)^T P_i``. Without measured
    points (contacts and distances only) the measurement frame is the URDF
    root and the markers start at the tool frame's origin. Each plane starts
    as the plane fitted to its contacts' nominal positions.

    Returns:
        The parametrisation with the planes' reference frames set, and the
        starting parameters.
    """
    phi = register(param, models)
    return _initial_planes(param, phi, [m for m in models if m.plane_names])


def register(param: Parametrisation, models: Sequence) -> np.ndarray:
    """Nominal geometry with the closed-form base and tool of the models' measured points (nominal without any)."""
    located = [m for m in models if hasattr(m, "registration_targets")]
    phi = param.nominal.copy()
    if located:
        # Marker points are targets 0..K-1; measured frame k's origin is target K + k.
        rotations, translations = _tool_frames(param, np.vstack([m.joint_positions for m in located]))
        width = param.n_markers + param.n_frames
        targets = np.concatenate([_place(m, param.n_markers, width) for m in located])
        base, points = register_base_and_tool(rotations, translations, targets)
        phi = param.with_base_and_tool(phi, base, points[: param.n_markers])
        pose_rows = np.concatenate([np.full(m.n_rows, m.tool_kind == "pose") for m in located])
        tool_frames = base.rotation @ rotations[pose_rows]  # the tool frame in the measurement frame, pose rows
        for k in range(param.n_frames):
            seen, measured = _frame_rotations([m for m in located if m.tool_kind == "pose"], k)
            relative = np.einsum("nji,njk->nik", tool_frames[seen], measured)
            phi = param.with_frame(phi, se3(_mean_rotation(relative), points[param.n_markers + k]), k)
    return phi


def _frame_rotations(models: Sequence, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Which pose rows saw measured frame ``k`` (over the models' rows), and its measured orientations there."""
    seen = [m.seen[:, k] if k < m.n_frames else np.zeros(m.n_rows, bool) for m in models]
    measured = [m.frame_rotations[s, k] for m, s in zip(models, seen) if s.any()]
    return np.concatenate(seen), np.concatenate(measured)


def _tool_frames(param: Parametrisation, joint_positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    state = chain_state(param.robot, param.robot.nominal_placements(), joint_positions)
    tool = param.robot.tool_in_last_joint
    return state.rotations[:, -1] @ tool.rotation, state.rotations[:, -1] @ tool.translation + state.translations[:, -1]


def _place(model, n_markers: int, width: int) -> np.ndarray:
    """(N, width, 3) registration targets of a model in its columns, NaN elsewhere."""
    targets = model.registration_targets()
    out = np.full((targets.shape[0], width, 3), np.nan)
    if model.tool_kind == "pose":
        out[:, n_markers : n_markers + targets.shape[1]] = targets
    else:
        out[:, : targets.shape[1]] = targets
    return out


def _initial_planes(param: Parametrisation, phi: np.ndarray, contacts: Sequence) -> tuple[Parametrisation, np.ndarray]:
    """Fit each plane to its contacts' predicted points; set its reference frame on the fitted normal."""
    frames = []
    for k, name in enumerate(param.planes):
        points = np.concatenate(
            [m.subset(np.array([p == name for p in m.planes]))._probe(param).predict(param, phi)[:, m.marker]
             for m in contacts]
        )
        centre = points.mean(axis=0)
        _, spread, vt = np.linalg.svd(points - centre)
        if points.shape[0] < 3 or spread[1] < 1e-3 * max(spread[0], 1e-12):
            raise DataError(f"plane '{name}': its contacts lie on a line; touch it at 3 points or more, spread out")
        frames.append(_frame_on_normal(vt[2]))
        phi[param.plane_slice.start + 3 * k + 2] = float(vt[2] @ centre)
    return param.with_plane_frames(frames), phi


def _frame_on_normal(normal: np.ndarray) -> np.ndarray:
    """A rotation whose z axis is ``normal``."""
    helper = np.eye(3)[np.argmin(np.abs(normal))]
    x = np.cross(helper, normal)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(normal, x), normal])


def _mean_rotation(rotations: np.ndarray) -> np.ndarray:
    """The rotation closest (chordal distance) to a set of rotations."""
    u, _, vt = np.linalg.svd(rotations.sum(axis=0))
    return u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt)) or 1.0]) @ vt


def points_given_base(rotations, translations, measured, seen, base: pin.SE3) -> np.ndarray:
    """Least-squares marker points in the tool frame for a fixed base.

    Marker ``k``'s rows ask ``R_i p = m_ik - t_i`` (root frame); the normal
    matrix ``sum R_i^T R_i`` is the row count times the identity, so the
    least-squares point is the mean of ``R_i^T (m_ik - t_i)``: every marker at once.
    """
    in_root = (measured - base.translation) @ base.rotation  # measured points in the root frame
    in_tool = np.einsum("nji,nkj->nki", rotations, in_root - translations[:, None, :])  # (N, K, 3)
    counts = seen.sum(axis=0)
    total = np.where(seen[:, :, None], in_tool, 0.0).sum(axis=0)
    return total / np.maximum(counts, 1)[:, None]
