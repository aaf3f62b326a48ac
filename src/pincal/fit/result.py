"""The outcome of a calibration, and what can be taken from it."""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import field
from functools import cached_property, partial

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.fit.covariance import gauge_directions, residual_noise, scaled_covariance
from pincal.fit.identifiability import Identifiability
from pincal.fit.local_blocks import ArrowNormal
from pincal.fit.problem import CalibrationProblem
from pincal.fit.sessions import base_blocks
from pincal.fit.solver import SolverResult
from pincal.model.parametrisation import Parametrisation


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
class StageResult:
    """One stage: its name, which parameters were free, the solver's outcome."""

    name: str
    free: np.ndarray
    solver: SolverResult


@dataclass(frozen=True, eq=False)  # holds arrays (or what holds them): compared by identity
class CalibrationResult:
    """Calibrated parameters with their uncertainty and residual statistics.

    Attributes:
        problem: The problem that was solved.
        phi: Calibrated parameter vector.
        identifiability: Identifiable set of the last stage.
        stages: Per-stage outcomes, in order.
        errors_before: (R, 3) measured - predicted position of every measured
            point (markers seen, or measured frame origins) [m], nominal
            geometry with its best base and tool.
        errors_after: (R, 3) the same for the calibrated model.
        noise: Estimated standard deviation of one weighted residual (1 = as stated).
        outliers: Per measurement model, the rows a robust loss found beyond
            its threshold (empty without a robust loss).
        robust_threshold: That threshold (noise units), or None.
        scale_observable: False if the measurements cannot tell the overall
            scale (plane contacts alone): the lengths then keep the nominal
            model's scale, which is an assumption, not a finding.
        noise_mode: How the noise level was taken (``"estimate"``, ``"stated"``
            or ``"known"``, see :func:`pincal.calibrate`); when estimated, the
            models' ``sigma`` are the estimate.
        geometric: With joint errors, the geometric calibration that their
            stage continued (the ``--model geometric`` fit of the same rows):
            the best geometry alone, what a URDF, a DH table or a UR file
            holds. None for a geometric calibration (it is its own).

    ``std`` and ``covariance`` (properties) are computed when first asked
    for: model selection fits several candidates and reports one.
    """

    problem: CalibrationProblem
    phi: np.ndarray
    _covariance_of: Callable[[], np.ndarray] = field(repr=False, compare=False)
    identifiability: Identifiability
    stages: tuple[StageResult, ...]
    errors_before: np.ndarray
    errors_after: np.ndarray
    noise: float
    outliers: tuple[np.ndarray, ...] = ()
    robust_threshold: float | None = None
    scale_observable: bool = True
    noise_mode: str = "stated"
    geometric: "CalibrationResult | None" = None

    @classmethod
    def from_solution(
        cls, target, phi, identifiability, stages, noise_known: bool = False, scale_observable: bool = True
    ) -> "CalibrationResult":
        """The result at ``phi`` of a (plain or robust) problem.

        With ``noise_known`` the covariance takes the stated noise as true;
        otherwise the noise is estimated from the residuals (``noise`` is then
        the ratio of the estimate to the stated noise). With the scale not
        observable, the covariance has no part along the scale (held there).
        """
        robust = getattr(target, "loss", None) is not None
        problem = target.problem if robust else target
        gauge = gauge_directions(problem.param, phi, scale_observable)
        if problem.local is not None:  # many markers: the covariance by the Schur complement of their blocks
            splits = target.linearize_split(phi)
            residual = np.concatenate([s.residual for s in splits[: len(problem.measurements)]])
            jacobian = (ArrowNormal.of(splits, problem.local), problem.local)
            problem.forget_linearization()
        else:
            residual, jacobian = target.linearize(phi)
            residual = residual[: problem.n_residuals]  # the prior's rows are not measurements
            problem.forget_linearization()
        if robust:  # the noise from the inliers' plain residuals: outliers, even bent by the loss, inflate it
            from pincal.fit.robust import inlier_residuals

            residual = inlier_residuals(target, phi)
        identified = identifiability.identified
        noise = residual_noise(residual, identified, gauge)
        factor = 1.0 if noise_known else noise**2
        if isinstance(jacobian, tuple):  # the arrowhead is small: kept until the covariance is asked for
            covariance_of = partial(scaled_covariance, jacobian, identified, gauge, factor)
        else:  # the dense Jacobian is not kept: computed now
            covariance_of = partial(np.asarray, scaled_covariance(jacobian, identified, gauge, factor))
        return cls(
            problem=problem,
            phi=phi,
            _covariance_of=covariance_of,
            identifiability=identifiability,
            stages=stages,
            errors_before=_position_errors(problem, stages[0].solver.phi),
            errors_after=_position_errors(problem, phi),
            noise=noise,
            outliers=tuple(target.outliers(phi)) if robust else (),
            robust_threshold=target.threshold if robust else None,
            scale_observable=scale_observable,
        )

    @cached_property
    def covariance(self) -> np.ndarray:
        """(P, P) covariance of the parameters (local coordinates for the base)."""
        return self._covariance_of()

    @cached_property
    def std(self) -> np.ndarray:
        """(P,) standard deviation of each parameter; NaN where not identifiable (the data says nothing of it:
        it is not "known to 0")."""
        covariance = self.covariance
        std = np.sqrt(np.diag(covariance))
        for name, block in base_blocks(self.param):  # base translations: std in the measurement frame
            rotation = _base_rotation(self.param, self.phi, name)
            t = block[:3]
            std[t] = np.sqrt(np.diag(rotation @ covariance[np.ix_(t, t)] @ rotation.T))
        # The covariance spans the identified parameters only: any other (held, or a weak one left to the
        # prior) has no standard deviation from the data, which NaN says and 0 would not.
        return np.where(self.identifiability.identified, std, np.nan)

    def gauge_directions(self) -> tuple[np.ndarray, ...]:
        """(P,) directions held as gauge (the overall scale when the data cannot see it): none of the
        solver's steps, the covariance or the held-out refits has a part along them."""
        return gauge_directions(self.param, self.phi, self.scale_observable)

    @property
    def param(self) -> Parametrisation:
        return self.problem.param

    @property
    def geometry_alone(self) -> "CalibrationResult":
        """The calibration whose geometry is best used alone, without joint errors (see ``geometric``).

        The whole model (this result: its own geometry with its joint
        errors) is exact only when used whole; with the joint errors left
        out, its geometry predicts worse than a geometric fit, since the
        errors' constant and smooth parts trade with encoder offsets and
        link parameters.
        """
        return self if self.geometric is None else self.geometric

    @property
    def converged(self) -> bool:
        return all(s.solver.converged for s in self.stages)

    @property
    def iterations(self) -> int:
        return sum(s.solver.iterations for s in self.stages)

    @property
    def rms_before(self) -> float:
        """RMS of the 3D position error norms [m], nominal geometry with its best base and tool."""
        return _rms(self.errors_before)

    @property
    def rms_after(self) -> float:
        """RMS of the 3D position error norms [m], calibrated model."""
        return _rms(self.errors_after)

    @property
    def rms_after_inliers(self) -> float:
        """RMS of the calibrated model's position errors on rows that are not outliers [m]."""
        keep = []
        for model, rows in zip(self.problem.measurements, self.outliers or [()] * len(self.problem.measurements)):
            keep.append(~np.isin(model.group_rows(), rows))
        return _rms(self.errors_after[np.concatenate(keep)])

    @property
    def n_rows(self) -> int:
        return sum(m.n_rows for m in self.problem.measurements)

    def orientation_rms(self, phi: np.ndarray | None = None) -> float | None:
        """RMS orientation error [rad] of pose rows (None without pose rows)."""
        phi = self.phi if phi is None else phi
        errors = [m.orientation_errors(self.param, phi) for m in self.problem.measurements if m.tool_kind == "pose"]
        return _rms(np.concatenate(errors)) if errors else None

    @property
    def base_placement(self) -> pin.SE3:
        """The URDF root in the measurement frame."""
        return self.param.base_placement(self.phi)

    @property
    def tool_points(self) -> np.ndarray:
        """(K, 3) marker points in the tool frame [m] (pose rows: the measured frame's origin)."""
        return self.param.tool_points(self.phi)

    @property
    def tool_placement(self) -> pin.SE3 | None:
        """The measured frame in the tool frame (pose rows), else None."""
        return self.param.tool_placement(self.phi) if self.param.has_frame else None

    @property
    def offsets(self) -> dict[str, float]:
        """Encoder offset per chain joint [rad] / [m]: reading + offset = model angle."""
        return self.param.offsets(self.phi)

    @property
    def joint_errors(self):
        """The calibrated joint errors as a :class:`~pincal.model.joint_correction.JointErrorCorrection`, or None (geometric)."""
        from pincal.model.joint_correction import JointErrorCorrection

        param = self.param
        if not param.has_joint_errors:
            return None
        return JointErrorCorrection(param.robot, param.error_models, param.error_terms, self.phi[param.error_slice].copy())

    def joint_correction(self, joint_positions: np.ndarray, payload: np.ndarray | None = None) -> np.ndarray:
        """(N, n) the configuration-dependent correction of (N, n) readings [rad]: model angle = reading + offset + it.

        Zero for a geometric calibration. ``payload``: (N,) masses [kg] where
        the compliance model takes them per row (default: its payload's mass).
        """
        rows = np.atleast_2d(np.asarray(joint_positions, dtype=float))
        errors = self.joint_errors
        return np.zeros_like(rows) if errors is None else errors(rows, payload)

    def chain_model(self) -> pin.Model:
        """The calibrated chain model (chain joints only)."""
        return self.param.model(self.phi)

    def model(self) -> pin.Model:
        """A copy of the robot's full Pinocchio model with the calibrated joint placements.

        Geometry and encoder offsets only: configuration-dependent joint errors
        are not in a Pinocchio model (see :meth:`joint_correction`, :meth:`predict`).
        """
        model = pin.Model(self.param.robot.model)
        for joint, placement in zip(self.param.robot.chain, self.param.joint_placements(self.phi)):
            model.jointPlacements[model.getJointId(joint.name)] = placement
        return model

    def joint_origins(self, fold_offsets: bool = True, changed_only: bool = True) -> dict[str, pin.SE3]:
        """Calibrated URDF ``<origin>`` of each chain joint whose placement changed (every one: ``changed_only=False``).

        Args:
            fold_offsets: Fold each encoder offset into its joint's origin
                (``origin * Rot(axis, offset)``), so that raw readings drive the
                URDF; if False, the origins carry the geometry only and the
                offsets must be added to the readings (see :attr:`offsets`).
            changed_only: Leave out joints whose placement stays exactly
                nominal, so that their URDF text is kept as it was.

        These are this result's own (the whole model's); the URDF a user loads
        alone holds :attr:`geometry_alone`'s.
        """
        nominal_origins = self.param.robot.urdf.joint_origins
        nominal = self.param.robot.chain_model.jointPlacements
        placements = self.param.joint_placements(self.phi, fold_offsets)
        unchanged = self.param.joint_placements(self.param.nominal)
        origins = {}
        for joint, placement, reference in zip(self.param.robot.chain, placements, unchanged):
            if changed_only and np.array_equal(placement.homogeneous, reference.homogeneous):
                continue
            origins[joint.name] = nominal_origins[joint.name] * nominal[joint.index].inverse() * placement
        return origins

    def write_urdf(self, path: str | os.PathLike, fold_offsets: bool = True) -> None:
        """Write the corrected URDF: the input with only chain joint origins changed.

        It holds :attr:`geometry_alone`: a URDF is loaded alone (no joint
        errors), so it gets the geometry that is best alone.
        """
        from pincal.io.urdf_export import write_patched_urdf

        write_patched_urdf(self.param.robot.urdf, path, self.geometry_alone.joint_origins(fold_offsets))

    def calibrated_robot(self):
        """The :class:`~pincal.use.calibrated.CalibratedRobot`: calibrated and nominal models, for use on the robot."""
        from pincal.use.calibrated import CalibratedRobot

        return CalibratedRobot.from_result(self)

    def compensate(self, joint_targets: np.ndarray):
        """Commands that make the calibrated robot put the tool where the nominal model puts it at each row.

        Args:
            joint_targets: (N, n) joint targets of the nominal model [rad] / [m], chain order.

        Returns:
            A :class:`~pincal.use.compensation.Compensation` (commands, corrections, residuals, unreached rows).
        """
        from pincal.use.compensation import compensate

        return compensate(self.calibrated_robot(), joint_targets)

    def solve_pose(self, poses: np.ndarray, seed: np.ndarray, frame: str = "base", continuity: bool = False):
        """Commands that put the calibrated robot's tool frame at (N, 4, 4) ``poses``, nearest to ``seed``.

        See :func:`pincal.use.compensation.solve_pose` (``frame`` ``"base"`` or
        ``"measurement"``; ``continuity`` seeds each row with the previous row's command).
        """
        from pincal.use.compensation import solve_pose

        return solve_pose(self.calibrated_robot(), poses, seed, frame, continuity)

    def predict(self, joint_positions: np.ndarray) -> np.ndarray:
        """(N, K, 3) marker positions (pose rows: frame origins) in the measurement frame [m].

        Everything calibrated applies: geometry, encoder offsets and joint errors.
        """
        return predict_points(self.param, self.phi, joint_positions)

    def parameter_table(self) -> list[dict]:
        """Every parameter: name, unit, value, std (None when not identifiable), nominal, identifiable."""
        rows, identified = [], self.identifiability.identified
        for i, p in enumerate(self.param.parameters):
            value = self.phi[i]
            rows.append(
                {
                    "name": p.name,
                    "unit": p.unit,
                    "value": float(value),
                    "std": float(self.std[i]) if identified[i] else None,
                    "nominal": float(self.param.nominal[i]) if p.block in ("joint", "error") else None,
                    "identifiable": bool(identified[i]),
                }
            )
        return rows


def predict_points(param: Parametrisation, phi: np.ndarray, joint_positions: np.ndarray) -> np.ndarray:
    """(N, K, 3) tool points of ``param`` at ``phi`` in the measurement frame [m]."""
    from pincal.measurements.scalar import unmeasured_points

    rows = np.atleast_2d(joint_positions)
    return unmeasured_points(rows, param.tool_points(phi).shape[0]).predict(param, phi)


def _base_rotation(param: Parametrisation, phi: np.ndarray, session: str) -> np.ndarray:
    """The rotation of the URDF root in a session's measurement frame ('' : the only session)."""
    if not session:
        return param.base_placement(phi).rotation
    view = param.session(session)
    return view.param.base_placement(view.local(phi)).rotation


def _position_errors(problem: CalibrationProblem, phi: np.ndarray) -> np.ndarray:
    return np.concatenate([m.position_errors(problem.param, phi) for m in problem.measurements])


def _rms(errors: np.ndarray) -> float:
    norms = np.linalg.norm(errors, axis=-1)
    return float(np.sqrt(np.nanmean(norms**2)))


