"""Drives and transmissions: from what a controller records to joint positions and joint torques.

A robot's drives are motors behind gears. Where a recording holds
motor-side signals (encoder angles, a current or torque command), the
transmission converts them:

    motor angles   q_m = G (q - o)            (G: gear matrix, o: position offsets)
    joint angles   q = G^-1 q_m + o
    joint torques  tau = G^T tau_m,  tau_m = k * s      (k: drive gain per motor, s: the recorded signal)

``G`` is diagonal (the gear ratios, signs included) plus coupling terms: a
wrist whose motor 6 turns 32 times per turn of joint 5 as well as of joint
6 has ``G[6, 5] = 32`` (Staubli TX40), so that motor 6's friction and
rotor inertia act on both joints (the columns ``G^T e_k``). Power is
conserved (``tau . qd = tau_m . q_m_dot``), which fixes ``tau = G^T tau_m``.

Without gear ratios ``G = 1``: the drive terms (friction, offsets, rotor
inertia) are then joint-side quantities.
"""

from __future__ import annotations

from dataclasses import field

import numpy as np

from pincal.records import dataclass
from pincal.errors import DataError


@dataclass(frozen=True)
class Transmission:
    """Gear matrix, drive gains and position offsets of the chain's drives, in chain order.

    Attributes:
        joint_names: The chain joints; drive ``k`` is the motor of joint ``k``.
        gear: (n, n) gear matrix ``G`` (motor angle per joint angle) [rad/rad, m/rad for prismatic].
        drive_gains: (n,) torque per unit of recorded signal ``k`` [N m per unit], or None where the
            recording holds joint torques (``.effort``) and nothing is converted.
        position_offsets: (n,) ``o`` added to the joint angles after ``G^-1`` [rad, m].
        motor_positions: The recorded positions are motor angles (converted by ``G^-1``).
    """

    joint_names: tuple[str, ...]
    gear: np.ndarray
    drive_gains: np.ndarray | None = None
    position_offsets: np.ndarray = field(default=None)  # type: ignore[assignment]
    motor_positions: bool = False

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        gear = np.asarray(self.gear, dtype=float)
        if gear.shape != (n, n) or not np.all(np.isfinite(gear)):
            raise DataError(f"the gear matrix must be {n} x {n} finite numbers")
        if abs(np.linalg.det(gear)) < 1e-12 * max(1.0, np.abs(gear).max()) ** n:
            raise DataError("the gear ratios and coupling give a singular gear matrix: motor angles would not "
                            "determine the joint angles")
        object.__setattr__(self, "gear", gear)
        offsets = np.zeros(n) if self.position_offsets is None else np.asarray(self.position_offsets, float)
        object.__setattr__(self, "position_offsets", offsets)

    @classmethod
    def direct(cls, joint_names: tuple[str, ...]) -> "Transmission":
        """No gears: joint readings and joint torques are recorded as they are."""
        return cls(tuple(joint_names), np.eye(len(joint_names)))

    @property
    def is_direct(self) -> bool:
        return bool(np.array_equal(self.gear, np.eye(len(self.joint_names))))

    @property
    def coupled(self) -> tuple[str, ...]:
        """The joints whose drives act on other joints too (off-diagonal gear terms)."""
        off = self.gear - np.diag(np.diag(self.gear))
        return tuple(name for k, name in enumerate(self.joint_names) if np.any(off[:, k]) or np.any(off[k]))

    def joint_positions(self, recorded: np.ndarray) -> np.ndarray:
        """(N, n) joint readings [rad, m] from the recorded positions (motor angles when ``motor_positions``)."""
        recorded = np.asarray(recorded, dtype=float)
        if not self.motor_positions:
            return recorded + self.position_offsets
        return np.linalg.solve(self.gear, recorded.T).T + self.position_offsets

    def joint_torques(self, signal: np.ndarray) -> np.ndarray:
        """(N, n) joint torques [N m, N] from the recorded motor signals ``s``: ``G^T (k * s)``."""
        if self.drive_gains is None:
            raise ValueError("no drive gains: the recording holds joint torques")
        signal = np.asarray(signal, dtype=float)
        missing = np.isnan(signal).any(axis=0)  # a motor without its signal: the joints it drives are unknown
        torques = (np.where(np.isnan(signal), 0.0, signal) * np.where(missing, 0.0, self.drive_gains)) @ self.gear
        unknown = (np.abs(self.gear[missing]) > 0).any(axis=0)
        torques[:, unknown] = np.nan
        return torques

    def motor_rates(self, joint_rates: np.ndarray) -> np.ndarray:
        """(N, n) motor velocities or accelerations ``G qd`` from the joint ones."""
        return np.asarray(joint_rates, dtype=float) @ self.gear.T

    def as_document(self) -> dict:
        """The transmission for a report, by joint name."""
        return {
            "formula": "q_motor = G (q - o); tau = G^T (k * signal)",
            "gear": self.gear.tolist(),
            "drive_gains": None if self.drive_gains is None else self.drive_gains.tolist(),
            "position_offsets": self.position_offsets.tolist(),
            "motor_positions": self.motor_positions,
            "joints": list(self.joint_names),
        }

    @classmethod
    def from_document(cls, document: dict, where: str) -> "Transmission":
        try:
            gains = document["drive_gains"]
            return cls(tuple(document["joints"]), np.array(document["gear"], float),
                       None if gains is None else np.array(gains, float),
                       np.array(document["position_offsets"], float), bool(document["motor_positions"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise DataError(f"{where}: the transmission is malformed ({exc})") from None


def parse_transmission(joint_names: tuple[str, ...], gear_ratios: str | None = None, coupling: list[str] | None = None,
                       drive_gains: str | None = None, position_offsets: str | None = None,
                       motor_positions: bool = False) -> Transmission:
    """A transmission from the command line's texts.

    Args:
        gear_ratios: ``JOINT=R,...`` (unnamed joints: 1).
        coupling: ``MOTOR_JOINT:JOINT=R`` each: the motor of MOTOR_JOINT turns R per unit of JOINT.
        drive_gains: ``JOINT=K,...``: torque per unit of the recorded ``.current`` signal, motor side.
        position_offsets: ``JOINT=O,...`` [rad, m] added to the joint angles.
        motor_positions: The recorded positions are motor angles.

    Raises:
        DataError: A joint that is not in the chain, a value that is not a finite number, a zero ratio.
    """
    n = len(joint_names)
    gear = np.eye(n)
    for k, ratio in _by_joint(gear_ratios, joint_names, "--gear-ratios").items():
        if ratio == 0.0:
            raise DataError(f"--gear-ratios: the ratio of {joint_names[k]} must not be zero")
        gear[k, k] = ratio
    for text in coupling or []:
        pair, _, value = text.partition("=")
        motor, colon, joint = pair.partition(":")
        if not colon or not value:
            raise DataError(f"--coupling takes MOTOR_JOINT:JOINT=RATIO, not {text!r}")
        row, column = _index(motor.strip(), joint_names, "--coupling"), _index(joint.strip(), joint_names, "--coupling")
        if row == column:
            raise DataError(f"--coupling {text!r}: a joint's own ratio goes in --gear-ratios")
        gear[row, column] = _number(value, f"--coupling {text!r}")
    gains = None
    if drive_gains is not None:
        given = _by_joint(drive_gains, joint_names, "--drive-gains")
        gains = np.array([given.get(k, np.nan) for k in range(n)])
    offsets = np.zeros(n)
    for k, value in _by_joint(position_offsets, joint_names, "--position-offsets").items():
        offsets[k] = value
    return Transmission(tuple(joint_names), gear, gains, offsets, motor_positions)


def _by_joint(text: str | None, joint_names: tuple[str, ...], flag: str) -> dict[int, float]:
    if text is None:
        return {}
    found: dict[int, float] = {}
    for item in text.split(","):
        name, equals, value = item.partition("=")
        if not equals:
            raise DataError(f"{flag} takes JOINT=VALUE,... (joint names as in the URDF), not {item!r}")
        k = _index(name.strip(), joint_names, flag)
        if k in found:
            raise DataError(f"{flag}: {name.strip()} is given twice")
        found[k] = _number(value, f"{flag} {name.strip()}")
    return found


def _index(name: str, joint_names: tuple[str, ...], flag: str) -> int:
    if name not in joint_names:
        raise DataError(f"{flag}: {name!r} is not a joint of the chain ({', '.join(joint_names)})")
    return joint_names.index(name)


def _number(text: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not np.isfinite(value) or abs(value) > 1e6:
        raise DataError(f"{where}: {text.strip()!r} is not a finite number")
    return value
