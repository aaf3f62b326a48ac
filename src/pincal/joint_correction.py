r"""Configuration-dependent joint corrections: the hook between joint readings and model angles.

A calibrated model is driven by *model angles*

.. math::

    \theta = c + e(c)

where ``c`` are the joint readings (or commands) in the calibrated URDF's
convention, encoder offsets already folded into the joint origins, and
``e`` a small, smooth correction that depends on the configuration
(harmonics of a joint's own reading, gravity compliance, ...). A purely
geometric calibration has ``e = 0``.

Compensation needs the inverse: the command ``c`` that gives a wanted model
angle ``theta*``. :func:`commands_for` solves ``c + e(c) = theta*`` by
fixed-point iteration, ``c <- theta* - e(c)``, which contracts as long as
``e`` changes by less than its argument does (``|de/dc| < 1``; joint errors
are milliradians per radian).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from pincal.errors import DataError

#: |c + e(c) - theta*| below this [rad] / [m] ends the fixed-point iteration.
COMMAND_TOLERANCE = 1e-13
#: Fixed-point iterations before a row is declared not to converge.
MAX_COMMAND_ITERATIONS = 100


@runtime_checkable
class JointCorrection(Protocol):
    """A configuration-dependent correction of the joint readings.

    ``__call__(readings)`` takes (N, n) readings [rad] / [m] in chain order
    (calibrated URDF's convention, offsets folded) and returns the (N, n)
    correction ``e`` such that the model angles are ``readings + e``.
    ``as_document()`` gives what :func:`correction_from_document` reads back.
    """

    def __call__(self, readings: np.ndarray) -> np.ndarray: ...

    def as_document(self) -> dict: ...


@dataclass(frozen=True)
class NoCorrection:
    """The correction of a geometric calibration: none (model angle = reading)."""

    def __call__(self, readings: np.ndarray) -> np.ndarray:
        return np.zeros_like(np.asarray(readings, dtype=float))

    def as_document(self) -> dict:
        return {"kind": "none"}


@dataclass(frozen=True, eq=False, repr=False)  # arrays: neither compared nor printed
class CommandSolution:
    """Commands for wanted model angles.

    Attributes:
        commands: (N, n) joint commands [rad] / [m].
        residual: (N,) max |c + e(c) - theta*| per row [rad] / [m].
        converged: (N,) True where the residual is below :data:`COMMAND_TOLERANCE`.
    """

    commands: np.ndarray
    residual: np.ndarray
    converged: np.ndarray


def commands_for(correction: JointCorrection, model_angles: np.ndarray) -> CommandSolution:
    """The commands ``c`` with ``c + e(c) = model_angles``, all rows at once (fixed-point iteration).

    Args:
        correction: The joint correction ``e``.
        model_angles: (N, n) wanted model angles [rad] / [m].
    """
    target = np.atleast_2d(np.asarray(model_angles, dtype=float))
    commands = target - correction(target)
    residual = _residual(correction, commands, target)
    for _ in range(MAX_COMMAND_ITERATIONS):
        if np.all(residual <= COMMAND_TOLERANCE):
            break
        commands = target - correction(commands)
        residual = _residual(correction, commands, target)
    return CommandSolution(commands, residual, residual <= COMMAND_TOLERANCE)


def _residual(correction: JointCorrection, commands: np.ndarray, target: np.ndarray) -> np.ndarray:
    return np.max(np.abs(commands + correction(commands) - target), axis=1, initial=0.0)


#: Readers of the joint-correction documents, by their ``kind``: one entry per correction model.
_READERS = {"none": lambda document, joint_names: NoCorrection()}


def correction_from_document(document: dict, joint_names: tuple[str, ...], source: str) -> JointCorrection:
    """The correction that :meth:`JointCorrection.as_document` wrote (``{"kind": ...}``).

    Raises:
        DataError: The kind is unknown (a file from a newer pincal, or edited).
    """
    kind = document.get("kind") if isinstance(document, dict) else None
    reader = _READERS.get(kind)
    if reader is None:
        raise DataError(f"{source}: joint correction of unknown kind {kind!r} (known: {', '.join(sorted(_READERS))})")
    return reader(document, joint_names)
