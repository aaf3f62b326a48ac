"""The chain's rigid bodies: which URDF links each one merges, their inertials and standard parameters.

In the chain model (:attr:`pincal.model.robot.Robot.chain_model`) every chain
joint carries one rigid body: its child link, every link fixed to it, and
every link behind a joint that is locked at neutral (fingers, a head, a
gripper). Pinocchio merges their inertias into ``model.inertias[joint]``.
Dynamic identification sees only those merged bodies; writing one back into
a URDF needs the links it is made of, which this module keeps.

Standard parameters of a body (Pinocchio's ``Inertia.toDynamicParameters``
order), expressed in the frame of the body's joint, about the joint origin:

    m [kg], mx, my, mz [kg m] (m times the centre of mass),
    Ixx, Ixy, Iyy, Ixz, Iyz, Izz [kg m^2] (rotational inertia about the joint origin).

The pseudo-inertia ``J = [[0.5 tr(I) 1 - I, h], [h^T, m]]`` (``I`` about the
joint origin, ``h = m c``) is linear in them; a body is physically
consistent (some mass density realises it: positive mass, triangle
inequalities of the principal moments) exactly when ``J`` is positive
semidefinite (Wensing, Kim, Slotine 2017).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.errors import RobotError
from pincal.io.urdf_document import parse_robot_xml
from pincal.model.robot import Robot

#: Suffixes of a body's 10 standard parameters, in Pinocchio's order, and their units.
STANDARD_SUFFIXES = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
STANDARD_UNITS = ("kg", "kg m", "kg m", "kg m", "kg m^2", "kg m^2", "kg m^2", "kg m^2", "kg m^2", "kg m^2")
#: Bodies whose merged URDF inertials differ from Pinocchio's by more than this are refused [relative].
_SUM_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Link:
    """One URDF link of a chain body.

    Attributes:
        name: The link's name in the URDF.
        placement: The link frame in the body's joint frame.
        inertia: The link's URDF inertial (zero without ``<inertial>``), about the link frame origin, in the link frame.
        has_inertial: Whether the URDF gives it an ``<inertial>`` element.
    """

    name: str
    placement: pin.SE3
    inertia: pin.Inertia
    has_inertial: bool


@dataclass(frozen=True)
class Body:
    """The rigid body moved by one chain joint.

    Attributes:
        joint: The chain joint's name.
        name: The joint's child link: the body's name in parameter names (``upper_arm_link.mx``).
        links: Every URDF link of the body.
        carrier: The link an identified change is written to: the heaviest link of the
            body (for most URDFs the joint's child link); the others keep their URDF inertials.
        nominal: The body's URDF inertia in the joint frame (Pinocchio's merged one).
    """

    joint: str
    name: str
    links: tuple[Link, ...]
    carrier: str
    nominal: pin.Inertia

    def carrier_link(self) -> Link:
        return next(link for link in self.links if link.name == self.carrier)

    def kept_inertia(self) -> pin.Inertia:
        """The links other than the carrier, in the joint frame, as the URDF gives them."""
        total = pin.Inertia.Zero()
        for link in self.links:
            if link.name != self.carrier:
                total += link.placement.act(link.inertia)
        return total

    def parameter_names(self) -> tuple[str, ...]:
        return tuple(f"{self.name}.{suffix}" for suffix in STANDARD_SUFFIXES)


def chain_bodies(robot: Robot) -> tuple[Body, ...]:
    """The chain's bodies, in chain order, with the URDF links each merges.

    Raises:
        RobotError: An ``<inertial>`` cannot be read, or the links' inertials do not add up
            to Pinocchio's body (a URDF feature this reading does not know).
    """
    inertials = read_inertials(robot.urdf.data, robot.urdf.source)
    model = robot.chain_model
    children = _joint_children(robot)
    bodies = []
    for joint in robot.chain:
        links = []
        for frame in model.frames:
            if frame.type == pin.FrameType.BODY and frame.parentJoint == joint.index:
                inertia = inertials.get(frame.name)
                links.append(Link(frame.name, pin.SE3(frame.placement),
                                  inertia if inertia is not None else pin.Inertia.Zero(), inertia is not None))
        nominal = pin.Inertia(model.inertias[joint.index])
        total = pin.Inertia.Zero()
        for link in links:
            total += link.placement.act(link.inertia)
        scale = max(1.0, float(np.abs(nominal.toDynamicParameters()).max()))
        if np.abs(total.toDynamicParameters() - nominal.toDynamicParameters()).max() > _SUM_TOLERANCE * scale:
            raise RobotError(f"{robot.urdf_path.name}: the links of joint {joint.name!r}'s body do not add up to the "
                             "body Pinocchio builds; their inertials cannot be written back")
        name = children[joint.name]
        carrier = max(links, key=lambda link: (link.inertia.mass, link.name == name)).name
        bodies.append(Body(joint.name, name, tuple(links), carrier, nominal))
    return tuple(bodies)


def standard_parameters(inertia: pin.Inertia) -> np.ndarray:
    """The 10 standard parameters of ``inertia`` (see the module's docstring)."""
    return np.array(inertia.toDynamicParameters(), dtype=float)


def inertia_from_parameters(parameters: np.ndarray) -> pin.Inertia:
    """The inverse of :func:`standard_parameters` (a zero mass gives a zero inertia)."""
    parameters = np.asarray(parameters, dtype=float)
    if parameters[0] == 0.0:
        return pin.Inertia.Zero()
    return pin.Inertia.FromDynamicParameters(parameters)


def pseudo_inertia(parameters: np.ndarray) -> np.ndarray:
    """The 4x4 pseudo-inertia ``[[0.5 tr(I) 1 - I, h], [h^T, m]]`` of 10 standard parameters."""
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = np.asarray(parameters, dtype=float)
    rotational = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    second = 0.5 * np.trace(rotational) * np.eye(3) - rotational
    h = np.array([hx, hy, hz])
    return np.block([[second, h[:, None]], [h[None, :], np.array([[m]])]])


def pseudo_inertia_map() -> np.ndarray:
    """(16, 10) matrix ``P`` with ``vec(J) = P @ parameters`` (row-major 4x4): the pseudo-inertia is linear."""
    return np.stack([pseudo_inertia(e).reshape(16) for e in np.eye(10)], axis=1)


def consistency_margin(parameters: np.ndarray) -> float:
    """The smallest eigenvalue of the pseudo-inertia: >= 0 when the body is physically consistent."""
    return float(np.linalg.eigvalsh(pseudo_inertia(parameters))[0])


def check_consistent(inertia: pin.Inertia, where: str, tolerance: float = 0.0) -> None:
    """Refuse an inertia that no mass density realises (negative mass, a triangle inequality broken).

    Raises:
        RobotError: Saying which and by how much.
    """
    if inertia.mass < -tolerance:
        raise RobotError(f"{where}: negative mass {inertia.mass:g} kg")
    moments = np.linalg.eigvalsh(np.asarray(inertia.inertia))
    a, b, c = moments
    slack = min(a, a + b - c)
    if slack < -tolerance * max(1.0, abs(c)):
        raise RobotError(f"{where}: principal moments {a:.6g}, {b:.6g}, {c:.6g} kg m^2 break the triangle inequality")


def characteristic_length(body: Body, next_placement: pin.SE3 | None) -> float:
    """A length for the body's parameter scales [m]: its centre of mass's distance, or to the next joint.

    At least 5 cm, so that a body whose centre lies on its joint axis still gets a scale.
    """
    lengths = [0.05, float(np.linalg.norm(body.nominal.lever))]
    if next_placement is not None:
        lengths.append(float(np.linalg.norm(next_placement.translation)))
    if body.nominal.mass > 0:
        lengths.append(math.sqrt(max(float(np.trace(body.nominal.inertia)), 0.0) / body.nominal.mass))
    return max(lengths)


def read_inertials(data: bytes, source: str) -> dict[str, pin.Inertia]:
    """Each link's ``<inertial>`` of URDF bytes, about the link frame origin, in the link frame.

    Raises:
        RobotError: A value that is not a finite number (with its line).
    """
    root = parse_robot_xml(data, source)
    found = {}
    for link in root.iterchildren("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        where = f"{source}, line {inertial.sourceline}: link {link.get('name')!r}"
        origin = inertial.find("origin")
        xyz = _numbers(origin.get("xyz") if origin is not None else None, 3, where + ": inertial origin xyz")
        rpy = _numbers(origin.get("rpy") if origin is not None else None, 3, where + ": inertial origin rpy")
        mass_element = inertial.find("mass")
        mass = _numbers(mass_element.get("value") if mass_element is not None else "0", 1, where + ": mass")[0]
        tensor = inertial.find("inertia")
        values = {k: 0.0 for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        if tensor is not None:
            for key in values:
                values[key] = _numbers(tensor.get(key, "0"), 1, f"{where}: inertia {key}")[0]
        moments = np.array([[values["ixx"], values["ixy"], values["ixz"]],
                            [values["ixy"], values["iyy"], values["iyz"]],
                            [values["ixz"], values["iyz"], values["izz"]]])
        rotation = pin.rpy.rpyToMatrix(rpy)
        found[link.get("name")] = pin.Inertia(mass, xyz, rotation @ moments @ rotation.T)
    return found


def _joint_children(robot: Robot) -> dict[str, str]:
    root = parse_robot_xml(robot.urdf.data, robot.urdf.source)
    return {joint.get("name"): joint.find("child").get("link") for joint in root.iterchildren("joint")}


def _numbers(text: str | None, count: int, where: str) -> np.ndarray:
    try:
        values = np.array([float(v) for v in (text or " ".join(["0"] * count)).split()])
    except ValueError:
        values = np.zeros(0)
    if values.size != count or not np.all(np.isfinite(values)):
        raise RobotError(f"{where}={text!r}: expected {count} finite number{'s' if count > 1 else ''}")
    return values
