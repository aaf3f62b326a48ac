"""The noise level during a calibration: the measurement models as weighted, and the residuals' ratio to it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from pincal.records import dataclass
from pincal.errors import DataError
from pincal.model.parametrisation import Parametrisation
from pincal.fit.sessions import bind

#: How the noise level is taken: estimated from the residuals (the stated noises are then only
#: relative weights), stated (weights as given; the covariance still scaled by the residuals),
#: or known (as given, for the weights and the covariance).
NOISE_MODES = ("estimate", "stated", "known")
#: The last stage is re-solved with the re-estimated noise until it changes by less than this fraction.
NOISE_SETTLED = 0.1


@dataclass(frozen=True)
class NoiseLevel:
    """The measurement models as weighted, and the residuals' ratio to their weights.

    Estimating: each update rescales the models' noise by the residual ratio
    (so the prior weighs against the noise the data really has). Stated:
    the weights stay, the ratio is kept for the noise-level identifiability
    test. Known: the ratio is 1.

    Attributes:
        mode: One of :data:`NOISE_MODES`.
        stated: The models as given.
        models: The models as weighted now.
        ratio: Residual scatter over the weights' noise (1 once estimated).
        scale: The factor on the stated noises (estimate mode).
    """

    mode: str
    stated: tuple
    models: tuple
    ratio: float = 1.0
    scale: float = 1.0

    @classmethod
    def of(cls, mode: str, models: tuple) -> "NoiseLevel":
        if mode not in NOISE_MODES:
            raise ValueError(f"noise must be one of {NOISE_MODES}, not {mode!r}")
        return cls(mode, models, models)

    def update(self, param: Parametrisation, phi: np.ndarray, n_free: int, robust=None) -> tuple["NoiseLevel", bool]:
        """Re-estimated from the residuals at ``phi`` (``n_free`` parameters fitted), and whether it changed materially.

        With a robust loss (``robust``: its ``factor``), measured points beyond
        ``factor`` times the median residual norm (the loss's own threshold)
        are left out: outliers would inflate the level, and an inflated level
        makes the data look weaker than it is.
        """
        if self.mode == "known":
            return self, False
        residual = np.concatenate([_inliers(m, m.compute_error(param, phi), robust) for m in bind(param, self.models)])
        dof = residual.size - n_free
        if dof <= 0:
            raise DataError(
                f"too few measurements to estimate the noise: {residual.size} residuals for {n_free} parameters; "
                "measure more configurations or state the noise"
            )
        ratio = float(np.sqrt(residual @ residual / dof))
        if not np.isfinite(ratio) or ratio <= 0.0:
            return self, False
        noise = self.scale * ratio
        changed = abs(noise / (self.scale * self.ratio) - 1.0) > NOISE_SETTLED
        if self.mode == "estimate":
            models = tuple(replace(m, sigma=m.sigma * noise) for m in self.stated)
            return replace(self, models=models, scale=noise, ratio=1.0), changed
        return replace(self, ratio=ratio), changed


def _inliers(model, residual: np.ndarray, robust) -> np.ndarray:
    """The residuals of the measured points within the robust loss's threshold (all of them without one)."""
    if robust is None or residual.size == 0:
        return residual
    groups = residual.reshape(-1, model.group_size)
    norms = np.linalg.norm(groups, axis=1)
    return groups[norms <= robust.factor * np.median(norms)].reshape(-1)
