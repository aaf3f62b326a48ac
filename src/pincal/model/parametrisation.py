r"""DH-plus-offset parametrisation of the chain, with base and tool blocks.

Each chain joint ``k`` gets an *axis frame* :math:`\hat A_k` rigidly attached
to its link, with z along the joint axis and origin on it. Joint ``k``'s
placement is described relative to the previous joint's axis frame by
Denavit-Hartenberg parameters, or by Hayati's where the two axes are
(nearly) parallel, so that no nominal value explodes:

.. math::

    \text{DH:}\quad \hat A_{k-1}^{-1}\hat A_k = R_z(\theta) T_z(d) T_x(a) R_x(\alpha) R_z(\gamma)

    \text{Hayati:}\quad \hat A_{k-1}^{-1}\hat A_k = R_z(\theta) T_x(a) R_x(\alpha) R_y(\beta) R_z(\gamma)

:math:`\gamma` is a constant (it points the x axis toward the next joint);
:math:`\theta` is a parameter only after a prismatic joint (after a revolute
joint it is that joint's encoder offset). Every joint also has an encoder
``offset`` (zero at nominal), folded into its URDF origin as
``origin * Rot(axis, offset)``. The first joint's placement relative to the
URDF root is fixed: it merges with the base block.

Blocks:
    joint ``NAME``: ``NAME.theta`` [rad], ``NAME.d`` [m], ``NAME.a`` [m],
        ``NAME.alpha`` [rad], ``NAME.beta`` [rad], ``NAME.offset`` [rad or m];
    base: the URDF root in the measurement frame, ``base.x/y/z`` [m] and the
        rotation vector ``base.rx/ry/rz`` [rad]; updated on SE(3);
    tool: each marker's point in the tool frame, ``markerK.x/y/z`` [m]; or,
        for pose measurements, each measured frame in the tool frame,
        ``tool.x/y/z`` [m] and ``tool.rx/ry/rz`` [rad] (the second frame
        ``tool2.*``, ...), updated on SE(3);
    planes (calibration table): each touched plane ``n . m = c`` in the
        measurement frame, ``plane.NAME.a/b`` (its normal is
        ``R0 normalize([a, b, 1])`` with ``R0`` fixed at the start) and
        ``plane.NAME.c`` [m];
    points (sockets, cones, holes): each named fixed point in the
        measurement frame, ``point.NAME.x/y/z`` [m];
    camera (image rows whose camera is calibrated too): its intrinsics,
        ``camera.fx/fy/cx/cy`` [px] and distortion ``camera.k1`` ... (see
        :mod:`pincal.measurements.camera`), started where ``nominal`` holds them;
    joint errors (last, only when models are given, :mod:`pincal.model.joint_errors`):
        weights of configuration-dependent corrections of the readings,
        ``NAME.harmonic.sin1`` [rad], ``NAME.compliance`` [rad/(N m)], ...;
        the model angle is ``reading + offset + features(reading) @ weights``.

Several sessions (the instrument or fixture moved between them) share the
joint blocks and own a base block each (and their tool blocks when the
markers were re-mounted): see :mod:`pincal.fit.sessions`. The parametrisation of
the whole campaign then holds each session's *view*, an ordinary
single-session parametrisation whose parameters map into the whole vector.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import field, replace
from functools import cached_property

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.model.joint_errors import ErrorTerm, model_terms, model_features
from pincal.model.link_placements import LinkPlacements
from pincal.model.joint_links import PARALLEL_AXES_THRESHOLD, JointLink, joint_links
from pincal.model.parameters import Parameter, block_layout
from pincal.model.robot import Robot
from pincal.transforms import se3


@dataclass(frozen=True, eq=False, repr=False)
class SessionView:
    """One session's parameters inside the whole campaign's vector.

    Attributes:
        name: The session's name.
        param: The session's own single-session parametrisation.
        indices: (P_session,) position in the whole vector of each of its parameters.
    """

    name: str
    param: "Parametrisation"
    indices: np.ndarray

    def local(self, phi: np.ndarray) -> np.ndarray:
        """The session's parameter vector taken from the whole one."""
        return phi[self.indices]


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
class Parametrisation:
    """All calibration parameters of a robot, its markers and its base.

    The parameter vector ``phi`` stacks the joint blocks (chain order), then
    the base block (6), then the marker points (3 each), then the measured
    frames (6 each) if pose rows are measured, then 3 per plane, then 3 per
    fixed point. With several sessions (``sessions``), the other sessions'
    blocks follow, and the base, tool, plane and point accessors are those of
    the first session's view. The joint error weights (``error_slice``), if
    joint error models are given, come last: shared by every session.
    """

    robot: Robot
    links: tuple[JointLink, ...]
    n_markers: int
    n_frames: int
    parameters: tuple[Parameter, ...]
    nominal: np.ndarray
    joint_slices: tuple[slice, ...]
    base_slice: slice
    tool_slice: slice
    _index: dict[str, int] = field(repr=False, compare=False)
    planes: tuple[str, ...] = ()
    plane_frames: tuple[np.ndarray, ...] = ()
    plane_slice: slice = field(default_factory=lambda: slice(0, 0))
    frame_slice: slice = field(default_factory=lambda: slice(0, 0))
    first_axis_frame: pin.SE3 = field(default_factory=pin.SE3.Identity, repr=False, compare=False)
    points: tuple[str, ...] = ()
    point_slice: slice = field(default_factory=lambda: slice(0, 0))
    sessions: tuple[SessionView, ...] = field(default=(), repr=False, compare=False)
    error_models: tuple = ()
    error_terms: tuple[ErrorTerm, ...] = ()
    error_slice: slice = field(default_factory=lambda: slice(0, 0))
    camera_slice: slice = field(default_factory=lambda: slice(0, 0))

    @property
    def has_joint_errors(self) -> bool:
        return bool(self.error_terms)

    def with_joint_errors(self, models: Sequence) -> "Parametrisation":
        """This parametrisation with a joint error block for ``models`` appended (weights zero at nominal).

        Raises:
            ValueError: It has one already.
        """
        if self.error_models:
            raise ValueError("the parametrisation has joint error models already")
        models = tuple(models)
        terms = model_terms(self.robot, models)
        start = len(self.parameters)
        added = tuple(
            Parameter(f"{self.robot.chain[t.joint].name}.{t.kind}", t.unit, "error", t.kind, self.robot.chain[t.joint].name)
            for t in terms
        )
        parameters = self.parameters + added
        weights = np.arange(start, len(parameters))
        views = tuple(  # every session's view reads the one shared block of weights
            SessionView(v.name, v.param.with_joint_errors(models), np.concatenate([v.indices, weights]))
            for v in self.sessions
        )
        return replace(
            self, parameters=parameters, nominal=np.concatenate([self.nominal, np.zeros(len(added))]),
            _index={p.name: i for i, p in enumerate(parameters)}, error_models=models, error_terms=terms,
            error_slice=slice(start, len(parameters)), sessions=views,
        )

    def transfer(self, other: "Parametrisation", phi: np.ndarray) -> np.ndarray:
        """``phi`` of ``other`` (the same robot and data, another set of blocks) in this parametrisation.

        Parameters of the same name keep their values; the others are nominal.
        """
        out = self.nominal.copy()
        for i, name in enumerate(other.names):
            if name in self._index:
                out[self._index[name]] = phi[i]
        return out

    def error_features(self, joint_positions: np.ndarray, payload: np.ndarray | None = None) -> np.ndarray:
        """(T, N) each joint error weight's feature at (N, n) readings (``payload``: (N,) masses [kg], or None)."""
        return model_features(self.robot, self.error_models, self.error_terms, joint_positions, payload)

    def joint_corrections(self, phi: np.ndarray, features: np.ndarray) -> np.ndarray:
        """(n, N) the correction ``features @ weights`` of each chain joint's reading [rad] at ``phi``."""
        weighted = phi[self.error_slice, None] * features
        out = np.zeros((len(self.links), features.shape[1]))
        np.add.at(out, [t.joint for t in self.error_terms], weighted)
        return out

    def lower_bounds(self) -> np.ndarray:
        """(P,) lowest value of each parameter: -inf, except the joint error weights that have a bound (compliances: 0)."""
        out = np.full(self.size, -np.inf)
        out[self.error_slice] = [t.lower for t in self.error_terms]
        return out

    @property
    def error_offset_rows(self) -> np.ndarray:
        """(T,) the index in phi of the encoder offset of each joint error weight's joint."""
        return np.array([self.joint_slices[t.joint].stop - 1 for t in self.error_terms], dtype=int)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def has_frame(self) -> bool:
        """True if pose rows are measured (at least one measured frame on the tool)."""
        return self.n_frames > 0

    @property
    def tool_kind(self) -> str:
        """``"points"`` (marker points only), ``"pose"`` (a measured frame only) or ``"mixed"``."""
        if self.has_frame:
            return "mixed" if self.n_markers else "pose"
        return "points"

    @property
    def size(self) -> int:
        return len(self.parameters)

    def index(self, name: str) -> int:
        """Position of the parameter called exactly ``name``."""
        return self._index[name]

    def joint_placements(self, phi: np.ndarray, fold_offsets: bool = True) -> list[pin.SE3]:
        """Pinocchio joint placements of the chain for parameters ``phi``.

        With ``fold_offsets=False`` the encoder offsets are left out (the
        placements then go with readings corrected by the offsets).
        """
        return [pin.SE3(r, t) for r, t in zip(*self.placement_arrays(phi, fold_offsets))]

    def placement_arrays(self, phi: np.ndarray, fold_offsets: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`joint_placements` as (n, 3, 3) rotations and (n, 3) translations [m], all joints at once."""
        return self._link_placements.evaluate(phi, fold_offsets)

    @cached_property
    def _link_placements(self) -> LinkPlacements:
        return LinkPlacements.of(self.links, self.joint_slices)

    def model(self, phi: np.ndarray) -> pin.Model:
        """A copy of the chain model with the joint placements of ``phi``."""
        model = pin.Model(self.robot.chain_model)
        for link, placement in zip(self.links, self.joint_placements(phi)):
            model.jointPlacements[link.joint.index] = placement
        return model

    def base_placement(self, phi: np.ndarray) -> pin.SE3:
        """The URDF root's placement in the measurement frame."""
        v = phi[self.base_slice]
        return se3(pin.exp3(v[3:]), v[:3])

    def tool_points(self, phi: np.ndarray) -> np.ndarray:
        """(K, 3) marker points in the tool frame [m] (without markers: the measured frame's origin)."""
        if not self.n_markers:
            return self.tool_placement(phi).translation[None, :]
        return phi[self.tool_slice].reshape(self.n_markers, 3)

    def tool_placement(self, phi: np.ndarray, k: int = 0) -> pin.SE3:
        """Measured frame ``k`` in the tool frame (pose measurements)."""
        v = phi[self.frame_slice][6 * k : 6 * k + 6]
        return se3(pin.exp3(v[3:]), v[:3])

    def point(self, phi: np.ndarray, k: int) -> np.ndarray:
        """(3,) fixed point ``k`` in the measurement frame [m]."""
        return phi[self.point_slice][3 * k : 3 * k + 3]

    def intrinsics(self, phi: np.ndarray) -> np.ndarray:
        """The camera's intrinsics vector (fx, fy, cx, cy [px], distortion), when they are parameters."""
        return phi[self.camera_slice]

    def plane(self, phi: np.ndarray, k: int) -> tuple[np.ndarray, float]:
        """Unit normal and offset [m] of plane ``k`` in the measurement frame (``n . m = c``)."""
        a, b, c = phi[self.plane_slice][3 * k : 3 * k + 3]
        u = np.array([a, b, 1.0])
        return self.plane_frames[k] @ (u / np.linalg.norm(u)), float(c)

    def plane_normal_derivatives(self, phi: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """d(normal)/da and d(normal)/db of plane ``k``."""
        a, b, _ = phi[self.plane_slice][3 * k : 3 * k + 3]
        u = np.array([a, b, 1.0])
        norm = np.linalg.norm(u)
        jac = (np.eye(3) - np.outer(u, u) / norm**2) / norm
        return self.plane_frames[k] @ jac[:, 0], self.plane_frames[k] @ jac[:, 1]

    def with_plane_frames(self, frames: Sequence[np.ndarray]) -> "Parametrisation":
        """The same parametrisation with the planes' reference frames ``R0`` set (in every session's view too)."""
        frames = tuple(np.asarray(f, dtype=float) for f in frames)
        by_name = dict(zip(self.planes, frames))
        sessions = tuple(
            replace(s, param=s.param.with_plane_frames([by_name[name] for name in s.param.planes])) for s in self.sessions
        )
        return replace(self, plane_frames=frames, sessions=sessions)

    def length_mask(self) -> np.ndarray:
        """(P,) True for the joint parameters that are lengths [m]."""
        return np.array([p.block == "joint" and p.unit == "m" for p in self.parameters])

    def offsets(self, phi: np.ndarray) -> dict[str, float]:
        """Encoder offset of each chain joint [rad] or [m]."""
        return {link.joint.name: float(phi[s][-1]) for link, s in zip(self.links, self.joint_slices)}

    def with_base_and_tool(self, phi: np.ndarray, base: pin.SE3, tool: np.ndarray | pin.SE3) -> np.ndarray:
        """A copy of ``phi`` with the base and tool blocks replaced.

        ``tool`` is the (K, 3) marker points, or the measured frame's SE3.
        """
        out = phi.copy()
        out[self.base_slice] = _se3_vector(base)
        if isinstance(tool, pin.SE3):
            return self.with_frame(out, tool)
        out[self.tool_slice] = np.asarray(tool, float).reshape(-1)
        return out

    def with_frame(self, phi: np.ndarray, frame: pin.SE3, k: int = 0) -> np.ndarray:
        """A copy of ``phi`` with measured frame ``k``'s placement replaced."""
        out = phi.copy()
        start = self.frame_slice.start + 6 * k
        out[start : start + 6] = _se3_vector(frame)
        return out

    def retract(self, phi: np.ndarray, delta: np.ndarray) -> np.ndarray:
        """Apply a step: additive for joint and tool blocks, ``B exp6(delta)`` for the base.

        The base step is the local (right) perturbation: translation and
        rotation expressed in the URDF root frame, matching the base columns
        of the Jacobian; so is each measured frame's (``X exp6(delta)``).
        With several sessions, each session's blocks are stepped by its view.
        """
        if self.sessions:
            return self.over_sessions(phi, lambda session, local: session.param.retract(local, session.local(delta)))
        out = phi + delta
        base = self.base_placement(phi) * pin.exp6(pin.Motion(delta[self.base_slice]))
        out = self.with_base_and_tool(out, base, out[self.tool_slice])
        for k in range(self.n_frames):
            step = delta[self.frame_slice][6 * k : 6 * k + 6]
            out = self.with_frame(out, self.tool_placement(phi, k) * pin.exp6(pin.Motion(step)), k)
        return out

    def over_sessions(self, phi: np.ndarray, function) -> np.ndarray:
        """The whole vector made of ``function(session, local phi)`` of every session.

        Shared blocks (joints, and the tool unless re-mounted) come out the same from
        every session, so writing them once per session is consistent.
        """
        out = np.zeros(self.size)
        for session in self.sessions:
            out[session.indices] = function(session, session.local(phi))
        return out

    def session(self, name: str) -> SessionView:
        """The view of the session called ``name``."""
        for session in self.sessions:
            if session.name == name:
                return session
        raise KeyError(name)


def _se3_vector(placement: pin.SE3) -> np.ndarray:
    """Translation [m] and rotation vector [rad] of a placement."""
    return np.concatenate([placement.translation, pin.log3(placement.rotation)])


def parametrise(
    robot: Robot,
    n_markers: int = 1,
    tool: str = "points",
    planes: Sequence[str] = (),
    frame: bool | int = False,
    points: Sequence[str] = (),
    joint_errors: Sequence = (),
    intrinsics: Sequence[tuple[str, float]] = (),
) -> Parametrisation:
    """The DH-plus-offset parametrisation of ``robot``, exact at nominal.

    Args:
        robot: The robot and its chain.
        n_markers: Number of marker points measured on the tool (K, may be 0 with a frame).
        tool: ``"points"`` (K marker points, and measured frames if ``frame``)
            or ``"pose"`` (measured frames only, at least one).
        planes: Names of the planes touched (calibration table), if any.
        frame: Measured frames on the tool (pose rows beside marker rows): a
            count, or True for one.
        points: Names of the fixed points (sockets) the tool point visits, if any.
        joint_errors: Joint error models (:mod:`pincal.model.joint_errors`), whose weights come last.
        intrinsics: (name, start value) of each camera intrinsic estimated (image rows), if any.
    """
    if tool not in ("points", "pose"):
        raise ValueError(f"tool must be 'points' or 'pose', not {tool!r}")
    n_frames = int(frame)
    if tool == "pose":
        n_markers, n_frames = 0, max(n_frames, 1)
    links = joint_links(robot)
    layout = block_layout(links, n_markers, n_frames, planes, points, [name for name, _ in intrinsics])
    parameters = layout.parameters
    nominal = np.concatenate([np.concatenate([link.nominal_values for link in links]),
                              np.zeros(len(parameters) - sum(len(link.kinds) for link in links))])
    nominal[layout.camera_slice] = [value for _, value in intrinsics]
    index = {p.name: i for i, p in enumerate(parameters)}
    if len(index) != len(parameters):
        raise ValueError("duplicate parameter names: joint, plane and point names must be unique")
    param = Parametrisation(
        robot, tuple(links), n_markers, n_frames, parameters, nominal, layout.joint_slices, layout.base_slice,
        layout.tool_slice, index, planes=tuple(planes), plane_frames=tuple(np.eye(3) for _ in planes),
        plane_slice=layout.plane_slice, frame_slice=layout.frame_slice, first_axis_frame=_first_axis_frame(robot, links[0]),
        points=tuple(points), point_slice=layout.point_slice, camera_slice=layout.camera_slice,
    )
    return param.with_joint_errors(joint_errors) if joint_errors else param


def _first_axis_frame(robot: Robot, first: JointLink) -> pin.SE3:
    """The first joint's axis frame in the URDF root frame (at nominal)."""
    return first.nominal_placement * first.axis_frame


__all__ = ["Parameter", "JointLink", "Parametrisation", "SessionView", "parametrise", "PARALLEL_AXES_THRESHOLD"]
