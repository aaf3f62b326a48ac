"""Where a campaign's fit starts: every session placed, the tool, fixed points and planes found in closed form.

On the nominal kinematics, in this order:

1. Each session with measured points (markers, pose origins) registers its
   measurement frame and its tool (:func:`pincal.fit.registration.register`).
2. Fixed points: in each session, where the tool point was at each named
   point, in the URDF root frame: the mean of the rows' tool points if the
   tool point is known, else the tool point and the places together by
   linear least squares (``R_i p + t_i = Q_j``, the pivot calibration of a
   probe); pivots seen by a ball bar only, by a sphere fit of the bar's lengths.
3. Sessions without measured points are placed by their fixed points: a
   rigid fit of each one's points (root frame) on the points already placed
   (measurement frame); the first that shares none with the others becomes
   the reference (its measurement frame is its URDF root).
4. Each fixed point is the mean of its placed positions; each plane the
   plane fitted to its contacts.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from pincal.errors import DataError
from pincal.model.parametrisation import Parametrisation, SessionView
from pincal.fit.registration import _frame_on_normal, _tool_frames, register
from pincal.fit.sessions import DEFAULT_SESSION
from pincal.fit.start_directions import start_models
from pincal.transforms import kabsch


def initial_campaign(param: Parametrisation, models: Sequence) -> tuple[Parametrisation, np.ndarray]:
    """The campaign's parametrisation (planes' reference frames set) and its starting parameters.

    Direction models (bearings, images) are started through stand-ins of measured points or poses
    (:mod:`pincal.fit.start_directions`).
    """
    models = start_models(param.robot, models)
    sessions = param.sessions or (SessionView("", param, np.arange(param.size)),)
    grouped = [[m for m in models if _session(m, param) == s.name] for s in sessions]
    local = [register(s.param, ms) for s, ms in zip(sessions, grouped)]
    placed = [any(hasattr(m, "registration_targets") for m in ms) for ms in grouped]
    phi = param.nominal.copy()
    written = np.zeros(param.size, bool)
    for s, values, known in sorted(zip(sessions, local, placed), key=lambda item: not item[2]):
        fresh = ~written[s.indices] if known else ~written[s.indices] & _owned_mask(s, param)
        phi[s.indices[fresh]] = values[fresh]
        written[s.indices[fresh]] = True
    places = _fixed_point_places(param, sessions, grouped, phi)
    phi = _place_sessions(param, sessions, phi, placed, places)
    return _planes(param, sessions, grouped, phi)


def _session(model, param: Parametrisation) -> str:
    return (model.session or DEFAULT_SESSION) if param.sessions else ""


def _owned_mask(session: SessionView, param: Parametrisation) -> np.ndarray:
    """(P_session,) True for the session's own parameters (its base, its re-mounted tool)."""
    return np.array([param.parameters[i].session is not None for i in session.indices], bool)


def _fixed_point_places(param, sessions, grouped, phi) -> dict[tuple[str, str], np.ndarray]:
    """Each (session, point)'s place in the session's URDF root frame [m]; the tool points solved on the way.

    ``phi`` gets the tool point of sessions that had none from measured points.
    """
    places: dict[tuple[str, str], np.ndarray] = {}
    for members in _tool_groups(param, sessions):
        visits = [(s, m) for s in members for m in grouped[s] if m.point_names]
        if not visits:
            continue
        rows = _visit_rows(sessions, visits)
        marker = visits[0][1].marker
        view = sessions[visits[0][0]]  # in the group, every view holding the marker maps it to the same place
        point = view.indices[view.param.tool_slice][3 * marker : 3 * marker + 3]
        if not any(_saw_marker(grouped[s], marker) for s in members) and rows["fixed"].any():
            phi[point] = _pivot(rows)
        _mean_places(rows, phi[point], places)
        _sphere_places(rows, phi[point], places)
    return places


def _saw_marker(models: Sequence, marker: int) -> bool:
    """Whether measured marker positions registered this marker's point."""
    return any(m.tool_kind == "points" and hasattr(m, "registration_targets") and m.n_markers > marker
               and m.seen[:, marker].any() for m in models)


def _tool_groups(param, sessions) -> list[list[int]]:
    """Sessions that share a tool point: all of them, or each alone when the markers were re-mounted."""
    shared = len(sessions) == 1 or any(
        p.block == "tool" and p.session is None for p in param.parameters
    )
    return [list(range(len(sessions)))] if shared else [[s] for s in range(len(sessions))]


def _visit_rows(sessions, visits) -> dict:
    """The tool frames (nominal, root frame) of every row that visits a point, with its label and length."""
    rotations, translations, labels, lengths, fixed = [], [], [], [], []
    for s, model in visits:
        r, t = _tool_frames(sessions[s].param, model.joint_positions)
        rotations.append(r)
        translations.append(t)
        labels += [(sessions[s].name, name) for name in model.points]
        is_bar = hasattr(model, "lengths")
        lengths.append(model.lengths if is_bar else np.full(model.n_rows, np.nan))
        fixed.append(np.full(model.n_rows, not is_bar))
    return {"R": np.concatenate(rotations), "t": np.concatenate(translations), "labels": labels,
            "lengths": np.concatenate(lengths), "fixed": np.concatenate(fixed)}


def _pivot(rows: dict) -> np.ndarray:
    """The tool point (tool frame) and places (root frame) that best put the tool point at its places.

    Linear least squares in (p, Q_1, ...): ``R_i p - Q_{j(i)} = -t_i`` over the fixed-point rows.
    """
    use = rows["fixed"]
    labels = [label for label, f in zip(rows["labels"], use) if f]
    order = sorted(set(labels))
    column = {label: k for k, label in enumerate(order)}
    n = int(use.sum())
    a = np.zeros((n, 3, 3 + 3 * len(order)))
    a[:, :, :3] = rows["R"][use]
    for i, label in enumerate(labels):
        k = 3 + 3 * column[label]
        a[i, :, k : k + 3] = -np.eye(3)
    solution = np.linalg.lstsq(a.reshape(3 * n, -1), -rows["t"][use].reshape(-1), rcond=None)[0]
    return solution[:3]


def _mean_places(rows: dict, point: np.ndarray, places: dict) -> None:
    """Each fixed point's place: the mean of its rows' tool points."""
    tips = np.einsum("nij,j->ni", rows["R"], point) + rows["t"]
    for label in {label for label, f in zip(rows["labels"], rows["fixed"]) if f}:
        mask = np.array([lab == label and f for lab, f in zip(rows["labels"], rows["fixed"])])
        places[label] = tips[mask].mean(axis=0)


def _sphere_places(rows: dict, point: np.ndarray, places: dict) -> None:
    """Pivots seen only by a ball bar: the centre of the sphere through the tool points (radius the lengths)."""
    tips = np.einsum("nij,j->ni", rows["R"], point) + rows["t"]
    for label in {label for label, f in zip(rows["labels"], rows["fixed"]) if not f} - set(places):
        mask = np.array([lab == label and not f for lab, f in zip(rows["labels"], rows["fixed"])])
        x, lengths = tips[mask], rows["lengths"][mask]
        a = np.column_stack([2.0 * x, -np.ones(len(x))])  # 2 x.Q - |Q|^2 = |x|^2 - L^2
        b = np.sum(x**2, axis=1) - lengths**2
        places[label] = np.linalg.lstsq(a, b, rcond=None)[0][:3]


def _place_sessions(param, sessions, phi, placed, places) -> np.ndarray:
    """Bases of the sessions without measured points, from their fixed points; then each point's mean place."""
    bases = {s.name: _base(phi, s) for s, known in zip(sessions, placed) if known}
    measured: dict[str, list[np.ndarray]] = {}

    def add(name: str) -> None:
        for (session, point), place in places.items():
            if session == name:
                measured.setdefault(point, []).append(bases[name].act(place))

    for name in bases:
        add(name)
    waiting = [s.name for s, known in zip(sessions, placed) if not known]
    while waiting:
        linked = [n for n in waiting if any(s == n and p in measured for s, p in places)]
        name = linked[0] if linked else waiting[0]  # none linked: a new reference frame (a gauge)
        common = sorted(p for s, p in places if s == name and p in measured)
        if common:
            source = np.array([places[(name, p)] for p in common])
            target = np.array([np.mean(measured[p], axis=0) for p in common])
            bases[name] = kabsch(source, target)
        else:
            bases[name] = pin.SE3.Identity()
        add(name)
        waiting.remove(name)
    for s in sessions:
        start = s.indices[s.param.base_slice]
        phi[start] = np.concatenate([bases[s.name].translation, pin.log3(bases[s.name].rotation)])
    for k, name in enumerate(param.points):
        if name not in measured:
            raise DataError(f"fixed point '{name}' cannot be placed: no row visits it")
        start = param.point_slice.start + 3 * k
        phi[start : start + 3] = np.mean(measured[name], axis=0)
    return phi


def _base(phi: np.ndarray, session: SessionView) -> pin.SE3:
    return session.param.base_placement(session.local(phi))


def _planes(param, sessions, grouped, phi) -> tuple[Parametrisation, np.ndarray]:
    """Fit each plane to its contacts' predicted points (every session's); set its reference frame on the normal."""
    frames = []
    for k, name in enumerate(param.planes):
        points = []
        for s, models in zip(sessions, grouped):
            for m in models:
                if name in m.plane_names:
                    touching = m.subset(np.array([p == name for p in m.planes]))
                    points.append(touching._probe(s.param).predict(s.param, s.local(phi))[:, m.marker])
        points = np.concatenate(points)
        centre = points.mean(axis=0)
        _, spread, vt = np.linalg.svd(points - centre)
        if points.shape[0] < 3 or spread[1] < 1e-3 * max(spread[0], 1e-12):
            raise DataError(f"plane '{name}': its contacts lie on a line; touch it at 3 points or more, spread out")
        frames.append(_frame_on_normal(vt[2]))
        phi[param.plane_slice.start + 3 * k + 2] = float(vt[2] @ centre)
    return param.with_plane_frames(frames), phi
