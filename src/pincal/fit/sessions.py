"""Sessions: several placements of the instrument (or fixture) in one calibration.

A *session* is one placement of the outside world relative to the robot:
the laser tracker set up again, the fixture moved to another spot on the
table. Sessions share the joint geometry; each owns its measurement frame's
placement (a base block) and, when the markers were re-mounted between
sessions, its marker points and measured frames. Named planes and fixed
points are features of the instrument or fixture, fixed in its frame, so
the same name in several sessions is the same feature seen from another
placement.

The whole campaign's parameter vector holds the shared blocks once and the
owned blocks once per session. Each session has a *view*: an ordinary
single-session :class:`~pincal.model.parametrisation.Parametrisation` whose
parameters map into the whole vector (Ceres would say: separate parameter
blocks sharing the joint blocks). Measurement models are evaluated on their
session's view, so none of them knows about sessions; :class:`SessionModel`
scatters their Jacobian columns into the whole vector.

With one session the campaign's parametrisation is the session's own: names
and layout are those of a single-session calibration.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from pincal.records import dataclass
from pincal.errors import DataError
from pincal.model.parametrisation import Parameter, Parametrisation, SessionView, parametrise
from pincal.model.robot import Robot

#: The session of models that name none, when there are several.
DEFAULT_SESSION = "default"


def session_names(models: Sequence) -> tuple[str, ...]:
    """The sessions of ``models`` in order of first appearance ('' is :data:`DEFAULT_SESSION`)."""
    names: list[str] = []
    for model in models:
        name = model.session or DEFAULT_SESSION
        if name not in names:
            names.append(name)
    return tuple(names)


def campaign_parametrisation(robot: Robot, models: Sequence, remounted: bool = False) -> Parametrisation:
    """The parametrisation of a campaign: one session's own, or the sessions' views over one vector.

    Args:
        robot: The robot.
        models: The measurement models, each naming its session.
        remounted: The markers (and measured frames) were re-mounted between
            sessions: each session gets its own marker points and frames.
    """
    names = session_names(models)
    needs = {name: _needs([m for m in models if (m.session or DEFAULT_SESSION) == name]) for name in names}
    if len(names) == 1:
        return _parametrise(robot, needs[names[0]])
    planes = sorted({p for n in needs.values() for p in n.planes})
    points = sorted({p for n in needs.values() for p in n.points})
    first = needs[names[0]]
    if remounted:
        head = parametrise(robot, first.markers, "points", planes, first.frames, points, intrinsics=first.intrinsics)
    else:
        markers, frames = max(n.markers for n in needs.values()), max(n.frames for n in needs.values())
        head = parametrise(robot, markers, "points", planes, frames, points, intrinsics=first.intrinsics)
    owned = _owned(remounted)
    own = {name: _parametrise(robot, needs[name]) for name in names}
    parameters = [_owned_by(p, names[0]) if owned(p) else p for p in head.parameters]
    for name in names[1:]:
        parameters += [_owned_by(p, name) for p in own[name].parameters if owned(p)]
    index = {p.name: i for i, p in enumerate(parameters)}
    if len(index) != len(parameters):
        raise DataError("session names collide with each other in parameter names: name the sessions apart")
    nominal = np.concatenate([head.nominal, np.zeros(len(parameters) - head.size)])
    views = []
    for name, view in own.items():
        indices = np.array([index[_owned_by(p, name).name if owned(p) else p.name] for p in view.parameters])
        nominal[indices] = view.nominal  # shared blocks are the same in every view; owned ones (a camera) its own
        views.append(SessionView(name, view, indices))
    return replace(head, parameters=tuple(parameters), nominal=nominal, _index=index, sessions=tuple(views))


def bind(param: Parametrisation, models: Sequence) -> tuple:
    """The models as the problem evaluates them: themselves (one session) or through their session's view."""
    if not param.sessions:
        return tuple(models)
    return tuple(bind_one(param, m) for m in models)


def bind_one(param: Parametrisation, model):
    """One model evaluated on the whole vector (itself with one session)."""
    if not param.sessions or isinstance(model, SessionModel):
        return model
    return SessionModel(model, param.session(model.session or DEFAULT_SESSION), param.size)


def base_blocks(param: Parametrisation) -> list[tuple[str, np.ndarray]]:
    """(session name, indices of its 6 base parameters in the whole vector), for every session."""
    if not param.sessions:
        return [("", np.arange(param.base_slice.start, param.base_slice.stop))]
    return [(s.name, s.indices[s.param.base_slice]) for s in param.sessions]


@dataclass(frozen=True, eq=False, repr=False)
class SessionModel:
    """A measurement model evaluated on its session's view of the whole parameter vector.

    Attributes:
        model: The model (it knows nothing of sessions).
        view: Its session's view.
        size: Length of the whole parameter vector.
    """

    model: object
    view: SessionView
    size: int

    @property
    def session(self) -> str:
        return self.view.name

    @property
    def tool_kind(self) -> str:
        return self.model.tool_kind

    @property
    def group_size(self) -> int:
        return self.model.group_size

    @property
    def sigma(self) -> float:
        return self.model.sigma

    @property
    def n_rows(self) -> int:
        return self.model.n_rows

    @property
    def joint_positions(self) -> np.ndarray:
        return self.model.joint_positions

    @property
    def n_residuals(self) -> int:
        return self.model.n_residuals

    def group_rows(self) -> np.ndarray:
        return self.model.group_rows()

    def subset(self, rows: np.ndarray) -> "SessionModel":
        return SessionModel(self.model.subset(rows), self.view, self.size)

    def compute_error(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        return self.model.compute_error(self.view.param, self.view.local(phi))

    def linearize(self, param: Parametrisation, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residuals and the Jacobian with its columns in the whole vector (F-ordered, like the models')."""
        residual, jacobian = self.model.linearize(self.view.param, self.view.local(phi))
        transposed = np.zeros((self.size, jacobian.shape[0]))
        transposed[self.view.indices] = jacobian.T
        return residual, transposed.T

    def linearize_split(self, param: Parametrisation, phi: np.ndarray):
        """The model's split Jacobian (:mod:`pincal.model.split_jacobian`) in the whole vector, or None if it has none."""
        split = getattr(self.model, "linearize_split", None)
        if split is None:
            return None
        return split(self.view.param, self.view.local(phi)).mapped(self.view.indices)

    def predict(self, param: Parametrisation, phi: np.ndarray):
        return self.model.predict(self.view.param, self.view.local(phi))

    def position_errors(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        return self.model.position_errors(self.view.param, self.view.local(phi))

    def orientation_errors(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        return self.model.orientation_errors(self.view.param, self.view.local(phi))


@dataclass(frozen=True, eq=False)  # a record of one run: compared by identity
class _Needs:
    """What a session's models need in its parametrisation."""

    markers: int
    frames: int
    planes: tuple[str, ...]
    points: tuple[str, ...]
    intrinsics: tuple[tuple[str, float], ...] = ()


def _needs(models: Sequence) -> _Needs:
    return _Needs(
        markers=max([m.n_markers for m in models if m.tool_kind == "points"], default=0),
        frames=max([m.n_frames for m in models], default=0),
        planes=tuple(sorted({p for m in models for p in m.plane_names})),
        points=tuple(sorted({p for m in models for p in m.point_names})),
        intrinsics=_intrinsics(models),
    )


def _intrinsics(models: Sequence) -> tuple[tuple[str, float], ...]:
    """The estimated intrinsics of a session's camera with their start values (one camera per session)."""
    cameras = {m.camera: m for m in models if getattr(m, "intrinsic_names", ())}
    if len(cameras) > 1:
        raise DataError(f"session '{models[0].session or DEFAULT_SESSION}' holds image rows of {len(cameras)} "
                        "cameras whose intrinsics are estimated: give each camera its own session")
    if not cameras:
        return ()
    model = next(iter(cameras.values()))
    return tuple(zip(model.intrinsic_names, (float(v) for v in model.camera.intrinsics)))


def _parametrise(robot: Robot, needs: _Needs) -> Parametrisation:
    return parametrise(robot, needs.markers, "points", needs.planes, needs.frames, needs.points,
                       intrinsics=needs.intrinsics)


def _owned(remounted: bool):
    """Which parameters a session owns: its base and camera, and its tool blocks when re-mounted."""
    blocks = ("base", "camera", "tool") if remounted else ("base", "camera")
    return lambda p: p.block in blocks


def _owned_by(p: Parameter, session: str) -> Parameter:
    return replace(p, name=f"session.{session}.{p.name}", session=session)


def check_campaign(models: Sequence, known_distances: Sequence = ()) -> None:
    """Refuse campaigns whose parts cannot be estimated: one line saying which part.

    A fixed point needs two rows (three unknowns; a ball-bar pivot, four
    lengths); a session needs more residuals than its own placement has
    unknowns (6), and three rows; a known distance must name visited points.
    """
    visits: dict[str, list[int]] = {}
    for model in models:
        for name in model.points if model.point_names else ():
            counts = visits.setdefault(name, [0, 0])
            counts[0 if not hasattr(model, "lengths") else 1] += 1
    for name, (fixed, bars) in visits.items():
        if fixed == 1 and bars == 0:
            raise DataError(f"point '{name}' is named by one row only: a fixed point needs two rows or more")
        if fixed == 0 and bars < 4:
            raise DataError(f"pivot '{name}' has {bars} ball-bar rows: its place (3 unknowns) needs 4 or more")
    names = session_names(models)
    if len(names) > 1:
        for name in names:
            members = [m for m in models if (m.session or DEFAULT_SESSION) == name]
            rows, residuals = sum(m.n_rows for m in members), sum(m.n_residuals for m in members)
            if rows < 3 or residuals <= 6:
                raise DataError(f"session '{name}' has {rows} rows ({residuals} residuals): too few to place its "
                                "measurement frame (at least 3 rows and more than 6 residuals)")
    from pincal.measurements.point_distance import PointDistance

    for known in known_distances:
        for name in (known.a, known.b) if isinstance(known, PointDistance) else ():
            if name not in visits:
                raise DataError(f"the known distance {known.a}-{known.b} names point '{name}', which no row visits")
