"""Holding fixed what the data cannot see: the overall scale of plane-contact calibrations.

Plane contacts carry no length: scaling the arm, the tool and the planes
together moves no contact off its plane, and the cost even falls to zero
with the arm shrunk to a point. The scale is then held at the nominal
model's, as the norm of the joint lengths: steps have no component along the
scale direction, and every accepted point is rescaled back onto that norm.
Pincal reports that the scale was not identified.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pincal.parametrisation import Parametrisation


@dataclass(frozen=True)
class ScaleGauge:
    """The overall scale, held at ``reference`` (norm of the joint lengths [m]).

    Attributes:
        param: The parametrisation.
        candidates: (P,) parameters the solve may move.
        reference: Norm of the joint lengths to keep.
    """

    param: Parametrisation
    candidates: np.ndarray
    reference: float

    @classmethod
    def at(cls, param: Parametrisation, candidates: np.ndarray, phi: np.ndarray) -> "ScaleGauge":
        return cls(param, candidates, float(np.linalg.norm(phi[param.length_mask()])))

    def direction(self, phi: np.ndarray) -> np.ndarray:
        """(P,) the scale direction at ``phi``, restricted to the candidates."""
        return self.param.scale_direction(phi) * self.candidates

    def fix(self, phi: np.ndarray) -> np.ndarray:
        """``phi`` rescaled so that its joint lengths have the reference norm."""
        norm = float(np.linalg.norm(phi[self.param.length_mask()]))
        return self.param.scaled(phi, self.reference / norm) if norm > 0 else phi
