"""Simulated robots and measurement campaigns with known truth.

The "true" robot differs from the nominal URDF the way real ones do: each
chain joint's URDF origin is off by a small rigid motion (machining and
assembly), and each encoder's zero is off by a small angle. The truth is
built in URDF terms, not in pincal's parametrisation, so recovering it
tests the parametrisation too. Optionally its joints also err with the
configuration: a first harmonic of each revolute joint's reading (encoder
eccentricity) and gravity compliance (:mod:`pincal.model.joint_errors`).
"""

from __future__ import annotations

import os

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.model.joint_errors import Compliance, Harmonic, Payload, model_terms
from pincal.model.kinematics import chain_state
from pincal.measurements import PlaneContacts, PoseMeasurements, PositionMeasurements
from pincal.model.robot import Robot
from pincal.transforms import joint_motion, se3


@dataclass(frozen=True)
class Perturbation:
    """Magnitudes of a simulated truth's errors (standard deviation of each norm).

    Attributes:
        translation: Joint origin position error [m].
        rotation: Joint origin orientation error [rad].
        offset: Encoder zero error [rad]; prismatic joints get a tenth of it in [m].
        harmonic: Standard deviation of each first-harmonic coefficient of a revolute joint [rad] (0: none).
        compliance: Mean torsional compliance of the revolute joints that gravity loads [rad/(N m)];
            each joint's is drawn uniformly between half and 1.5 times it (0: none).
    """

    translation: float = 0.5e-3
    rotation: float = 3e-3
    offset: float = 1e-3
    harmonic: float = 0.0
    compliance: float = 0.0


@dataclass(frozen=True)
class Truth:
    """A simulated real robot, instrument placement and markers.

    Attributes:
        robot: The nominal robot.
        origin_errors: Per chain joint, the rigid error of its URDF origin
            (``origin_true = origin_nominal * error``).
        offsets: Per chain joint, the encoder zero error [rad] / [m].
        base: The URDF root in the measurement frame.
        tool_points: (K, 3) marker points in the tool frame [m].
        tool_placement: The measured frame in the tool frame (pose campaigns).
        joint_errors: The configuration-dependent joint errors (a
            :class:`~pincal.model.joint_correction.JointErrorCorrection`), or None:
            the true joint angle is ``reading + offset + joint_errors(reading)``.
    """

    robot: Robot
    origin_errors: dict[str, pin.SE3]
    offsets: dict[str, float]
    base: pin.SE3
    tool_points: np.ndarray
    tool_placement: pin.SE3
    joint_errors: object = None

    def joint_angles(self, joint_positions: np.ndarray) -> np.ndarray:
        """(N, n) the true joint angles (offsets folded in the placements) at (N, n) readings."""
        readings = np.atleast_2d(np.asarray(joint_positions, dtype=float))
        return readings if self.joint_errors is None else readings + self.joint_errors(readings)

    def joint_placements(self) -> list[pin.SE3]:
        """True Pinocchio joint placements of the chain, offsets folded in."""
        nominal = self.robot.chain_model.jointPlacements
        return [
            nominal[j.index] * self.origin_errors[j.name] * joint_motion(j.axis, self.offsets[j.name], j.prismatic)
            for j in self.robot.chain
        ]

    def chain_model(self) -> pin.Model:
        model = pin.Model(self.robot.chain_model)
        for joint, placement in zip(self.robot.chain, self.joint_placements()):
            model.jointPlacements[joint.index] = placement
        return model

    def measure(self, joint_positions: np.ndarray, noise: float = 0.0, rng: np.random.Generator | None = None) -> np.ndarray:
        """(N, K, 3) marker positions in the measurement frame [m], with Gaussian noise per coordinate."""
        rotations, translations = self._tool_frames(joint_positions)
        in_root = np.einsum("nij,kj->nki", rotations, self.tool_points) + translations[:, None]
        points = in_root @ self.base.rotation.T + self.base.translation
        if noise > 0.0:
            points = points + (rng or np.random.default_rng()).normal(0.0, noise, points.shape)
        return points

    def measure_poses(
        self,
        joint_positions: np.ndarray,
        noise: float = 0.0,
        rotation_noise: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Poses of the measured frame in the measurement frame: (N, 3) positions [m], (N, 3, 3) rotations.

        Noise: Gaussian per position coordinate [m], and a rotation vector with
        Gaussian components [rad] applied in the measured frame.
        """
        rng = rng or np.random.default_rng()
        rotations, translations = self._tool_frames(joint_positions)
        x = self.tool_placement
        positions = (rotations @ x.translation + translations) @ self.base.rotation.T + self.base.translation
        frames = np.einsum("ij,njk->nik", self.base.rotation, rotations @ x.rotation)
        if noise > 0.0:
            positions = positions + rng.normal(0.0, noise, positions.shape)
        if rotation_noise > 0.0:
            frames = np.array([f @ pin.exp3(rng.normal(0.0, rotation_noise, 3)) for f in frames])
        return positions, frames

    def _tool_frames(self, joint_positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tool frame rotations (N, 3, 3) and origins (N, 3) in the root frame, true geometry."""
        state = chain_state(self.robot, self.joint_placements(), self.joint_angles(joint_positions))
        tool = self.robot.tool_in_last_joint
        r = state.rotations[:, -1]
        return r @ tool.rotation, r @ tool.translation + state.translations[:, -1]

    def joint_origins(self) -> dict[str, pin.SE3]:
        """True URDF ``<origin>`` of each chain joint (offsets folded in)."""
        nominal = self.robot.urdf.joint_origins
        return {
            j.name: nominal[j.name] * self.origin_errors[j.name] * joint_motion(j.axis, self.offsets[j.name], j.prismatic)
            for j in self.robot.chain
        }

    def write_urdf(self, path: str | os.PathLike) -> None:
        """The true robot as a URDF (the nominal file with chain joint origins changed)."""
        from pincal.io.urdf_export import write_patched_urdf

        write_patched_urdf(self.robot.urdf, path, self.joint_origins())


def perturbed_truth(
    robot: Robot,
    rng: np.random.Generator,
    perturbation: Perturbation = Perturbation(),
    n_markers: int = 1,
    base: pin.SE3 | None = None,
    payload: Payload = Payload(),
) -> Truth:
    """A random true robot near the nominal one.

    Args:
        robot: The nominal robot.
        rng: Random generator (seed it for reproducible results).
        perturbation: Error magnitudes (joint errors only where their magnitude is not zero).
        n_markers: Number of markers on the tool.
        base: The URDF root in the measurement frame (default: a laser
            tracker about 2.5 m away, arbitrarily oriented).
        payload: The payload on the tool, for the gravity torques of the compliance.
    """
    errors, offsets = {}, {}
    for joint in robot.chain:
        v = _random_vector(rng, perturbation.translation)
        w = _random_vector(rng, perturbation.rotation)
        errors[joint.name] = pin.exp6(pin.Motion(np.concatenate([v, w])))
        scale = 0.1 if joint.prismatic else 1.0  # 1 mrad ~ 0.1 mm for a slide
        offsets[joint.name] = float(rng.normal(0.0, perturbation.offset * scale))
    if base is None:
        direction = rng.normal(size=3)
        base = se3(pin.exp3(rng.uniform(-np.pi, np.pi, 3)), 2.5 * direction / np.linalg.norm(direction))
    points = rng.uniform(-0.08, 0.08, (n_markers, 3)) + np.array([0.0, 0.0, 0.06])
    camera = se3(pin.exp3(rng.uniform(-np.pi, np.pi, 3)), rng.uniform(-0.08, 0.08, 3))
    return Truth(robot, errors, offsets, base, points, camera, _joint_errors(robot, rng, perturbation, payload))


def _joint_errors(robot: Robot, rng: np.random.Generator, perturbation: Perturbation, payload: Payload):
    """Random joint errors of the magnitudes asked for (drawn after everything else: seeds keep their truths)."""
    from pincal.model.joint_correction import JointErrorCorrection

    models = ((Harmonic(),) if perturbation.harmonic > 0 else ()) + \
        ((Compliance(payload),) if perturbation.compliance > 0 else ())
    if not models:
        return None
    terms = model_terms(robot, models)
    weights = np.array([rng.uniform(0.5, 1.5) * perturbation.compliance if t.model == "compliance"
                        else rng.normal(0.0, perturbation.harmonic) for t in terms])
    return JointErrorCorrection(robot, models, terms, weights)


@dataclass(frozen=True)
class Instrument:
    """A measuring instrument's noise: per position coordinate [m] (per angle [rad] for theodolites),
    per orientation axis [rad] (poses)."""

    name: str
    noise: float
    rotation_noise: float | None = None
    unit: str = "m"


#: Typical instruments: a laser tracker (5-20 um), motion capture (~0.1 mm), a camera on a marker board (poses),
#: a two-socket fixture (the ball seats to ~10 um), a ball bar (~1 um), a gauge between pairs of rows.
INSTRUMENTS = {
    "tracker": Instrument("laser tracker", 10e-6),
    "mocap": Instrument("motion capture", 0.1e-3),
    "camera": Instrument("camera on a marker board", 0.3e-3, 1e-3),
    "fixture": Instrument("two-socket fixture", 10e-6),
    "ballbar": Instrument("ball bar on three pivots", 1e-6),
    "gauge": Instrument("gauge between pairs of rows", 5e-6),
    "theodolite": Instrument("theodolite stations", 5 * 4.84813681109536e-06, unit="rad"),  # 5 arc seconds
    "cameras": Instrument("fixed cameras watching a marker body on the tool", 0.3, unit="px"),
    "wrist-camera": Instrument("wrist camera over a checkerboard", 0.3, unit="px"),
    "tool-board": Instrument("fixed cameras watching a checkerboard on the tool", 0.3, unit="px"),
}


def free_joint_positions(
    robot: Robot, n_rows: int, rng: np.random.Generator, margin: float = 0.05, collision=None, max_tries: int = 100
) -> np.ndarray:
    """(n, joints) random readings inside the limits, and free of self-collision if a checker is given."""
    if collision is None:
        return robot.random_joint_positions(n_rows, rng, margin)
    rows: list[np.ndarray] = []
    for _ in range(max_tries):
        candidates = robot.random_joint_positions(2 * (n_rows - len(rows)) + 4, rng, margin)
        rows.extend(candidates[collision.is_free(candidates)])
        if len(rows) >= n_rows:
            return np.array(rows[:n_rows])
    raise RuntimeError(f"found only {len(rows)} collision-free configurations of {n_rows}")


def simulate_campaign(
    truth: Truth, n_rows: int, noise: float, rng: np.random.Generator, margin: float = 0.05, collision=None
) -> PositionMeasurements:
    """A measurement campaign: random configurations inside the limits (and collision-free), noisy marker positions."""
    joint_positions = free_joint_positions(truth.robot, n_rows, rng, margin, collision)
    points = truth.measure(joint_positions, noise, rng)
    return PositionMeasurements(joint_positions, points, sigma=max(noise, 1e-9))


def simulate_pose_campaign(
    truth: Truth,
    n_rows: int,
    noise: float,
    rotation_noise: float,
    rng: np.random.Generator,
    margin: float = 0.05,
    collision=None,
) -> PoseMeasurements:
    """A campaign of measured poses (a camera on a marker board, say)."""
    joint_positions = free_joint_positions(truth.robot, n_rows, rng, margin, collision)
    positions, rotations = truth.measure_poses(joint_positions, noise, rotation_noise, rng)
    lever = noise / rotation_noise if noise > 0 and rotation_noise > 0 else 0.1
    return PoseMeasurements(joint_positions, positions, rotations, sigma=max(noise, 1e-9), lever=lever)


def _random_vector(rng: np.random.Generator, magnitude: float) -> np.ndarray:
    """A vector whose norm has RMS ``magnitude``."""
    return rng.normal(0.0, magnitude / np.sqrt(3.0), 3)


@dataclass(frozen=True)
class Plane:
    """A plane ``normal . m = offset`` in the measurement frame (unit normal, offset [m])."""

    name: str
    normal: np.ndarray
    offset: float


def table_planes(truth: Truth, rng: np.random.Generator, names=("A", "B", "C")) -> tuple[Plane, ...]:
    """Mutually orthogonal planes through a reachable point of the workspace (a calibration table's faces)."""
    sample = truth.measure(truth.robot.random_joint_positions(200, rng, 0.1))[:, 0]
    centre = np.median(sample, axis=0)
    axes = pin.exp3(rng.uniform(-np.pi, np.pi, 3))
    return tuple(Plane(name, axes[:, k], float(axes[:, k] @ centre)) for k, name in enumerate(names))


def simulate_plane_contacts(
    truth: Truth,
    planes: tuple[Plane, ...],
    contacts_per_plane: int,
    noise: float,
    rng: np.random.Generator,
    margin: float = 0.05,
) -> PlaneContacts:
    """Contacts of marker 1 with each plane at configurations inside the limits.

    Each configuration starts random and is pulled onto the plane by
    least-norm Newton steps on the joints; ``noise`` [m] is the contact's
    standard deviation along the normal (it is applied to the point before the
    pull, so the contact really lies ``noise`` off the plane).
    """
    rows, names = [], []
    for plane in planes:
        while sum(n == plane.name for n in names) < contacts_per_plane:
            q = _onto_plane(truth, plane, truth.robot.random_joint_positions(1, rng, margin)[0], rng.normal(0, noise))
            if q is not None:
                rows.append(q)
                names.append(plane.name)
    return PlaneContacts(np.array(rows), tuple(names), sigma=max(noise, 1e-9))


def _onto_plane(truth: Truth, plane: Plane, q: np.ndarray, miss: float) -> np.ndarray | None:
    lower = np.array([j.lower for j in truth.robot.chain])
    upper = np.array([j.upper for j in truth.robot.chain])
    model = truth.chain_model()
    data = model.createData()
    for _ in range(30):
        point, jacobian = _marker_and_jacobian(truth, model, data, q)
        distance = plane.normal @ point - plane.offset - miss
        if abs(distance) < 1e-12:
            return q if np.all((q >= lower) & (q <= upper)) else None
        gradient = plane.normal @ jacobian
        q = q - gradient * distance / (gradient @ gradient)
    return None


def _marker_and_jacobian(truth: Truth, model: pin.Model, data: pin.Data, q: np.ndarray):
    """Marker 1 in the measurement frame [m] and its derivative (3, n) with respect to the readings."""
    configuration = truth.robot.configuration(truth.joint_angles(q[None]))[0]
    frame = truth.robot.tool_frame_id
    pin.computeJointJacobians(model, data, configuration)
    pin.updateFramePlacements(model, data)
    jacobian = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
    tool = data.oMf[frame]
    lever = tool.rotation @ truth.tool_points[0]
    linear = jacobian[:3] + np.cross(jacobian[3:].T, lever).T
    return truth.base.act(tool.translation + lever), truth.base.rotation @ linear
