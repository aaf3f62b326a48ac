"""The stages of a calibration: which parameter blocks each solve frees, in order.

Calibrate the worst-known quantities first (the instrument's placement and
the markers, then the encoder offsets), then everything; joint errors
beyond geometry come last, with everything else.
"""

from __future__ import annotations

import numpy as np

from pincal.records import dataclass
from pincal.model.parametrisation import Parametrisation


@dataclass(frozen=True)
class Stage:
    """One solve of a staged calibration: which parameter kinds are free.

    Attributes:
        name: Shown in reports.
        blocks: Parameter blocks freed (``"base"``, ``"tool"``, ``"plane"``, ``"point"``, ``"camera"``, ``"joint"``).
        joint_kinds: If given, only these joint parameter kinds are freed.
    """

    name: str
    blocks: frozenset[str]
    joint_kinds: frozenset[str] | None = None

    def candidates(self, param: Parametrisation) -> np.ndarray:
        """(P,) mask of the parameters this stage may free."""
        return np.array(
            [
                p.block in self.blocks and (p.block != "joint" or self.joint_kinds is None or p.kind in self.joint_kinds)
                for p in param.parameters
            ]
        )


# A camera's intrinsics, when estimated, are free with the base and tool: the instrument's own parameters.
BASE_AND_TOOL = Stage("base and tool", frozenset({"base", "tool", "plane", "point", "camera"}))


OFFSETS = Stage("encoder offsets", frozenset({"base", "tool", "plane", "point", "camera", "joint"}),
                frozenset({"offset"}))


FULL = Stage("full geometry", frozenset({"base", "tool", "plane", "point", "camera", "joint"}))


#: Calibrate the worst-known quantities first, then everything.
DEFAULT_STAGES = (BASE_AND_TOOL, OFFSETS, FULL)


#: After the geometry: the joint error weights, with everything else.
JOINT_ERRORS = Stage("joint errors", frozenset({"base", "tool", "plane", "camera", "joint", "error"}))
