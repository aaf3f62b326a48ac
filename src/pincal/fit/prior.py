"""Priors on the joint parameters: a residual block that keeps weak directions near nominal.

With few rows, directions that the data barely sees (a condition number in
the thousands) absorb noise and unmodelled effects: the fit drifts by
centimetres and tenths of radians and predicts new configurations worse
than the nominal model. A Gaussian prior around the nominal geometry, as
wide as real tolerances, costs nothing where the data is strong and stops
that drift where it is weak.

The block adds, for each joint parameter, the residual
``(nominal - phi) / sigma`` (dimensionless, like the measurement residuals
divided by their noise). Joint error weights (:mod:`pincal.model.joint_errors`)
have nominal zero: harmonic coefficients the standard deviation
``harmonic``, compliances ``deflection / scale`` with ``scale`` the RMS
gravity torque on the joint over its workspace (so that the deflection
they bring is ``deflection`` RMS). Compliances are also bounded below by
zero in the fit, which makes their prior a half-normal one.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from pincal.records import dataclass
from pincal.model.parametrisation import Parametrisation


@dataclass(frozen=True)
class Prior:
    """Standard deviations of the joint parameters around nominal.

    Attributes:
        length: ``d``, ``a`` and prismatic offsets [m].
        angle: ``alpha``, ``beta`` and ``theta`` [rad].
        offset: Encoder offsets of revolute joints [rad].
        harmonic: Harmonic coefficients of joint errors [rad].
        deflection: RMS joint deflection under gravity over the workspace [rad] (compliance weights).
    """

    length: float = 5e-3
    angle: float = 10e-3
    offset: float = 50e-3
    harmonic: float = 0.5e-3
    deflection: float = 1e-3

    def sigmas(self, param: Parametrisation) -> np.ndarray:
        """(P,) prior standard deviation per parameter; inf where there is none (base, tool). Read only."""
        return _sigmas(self, param)

    def _joint_error_sigma(self, term) -> float:
        """The standard deviation of one joint error weight (see the module docstring; a model's own width first)."""
        if term.model == "harmonic":
            return self.harmonic if term.width is None else term.width
        if term.model == "compliance":
            return (self.deflection if term.width is None else term.width) / term.scale
        raise ValueError(f"no prior for joint error model {term.model!r}")

    def compute_error(self, param: Parametrisation, phi: np.ndarray) -> np.ndarray:
        """Weighted prior residuals (nominal - phi) / sigma over the joint parameters."""
        sigmas = self.sigmas(param)
        rows = np.isfinite(sigmas)
        return (param.nominal[rows] - phi[rows]) / sigmas[rows]

    def linearize(self, param: Parametrisation, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Prior residuals and their Jacobian (of the "prediction" phi)."""
        sigmas = self.sigmas(param)
        rows = np.isfinite(sigmas)
        jacobian = np.zeros((int(rows.sum()), param.size))
        jacobian[np.arange(jacobian.shape[0]), np.flatnonzero(rows)] = 1.0 / sigmas[rows]
        return self.compute_error(param, phi), jacobian


#: 5 mm, 10 mrad, 50 mrad: wider than machining and assembly tolerances, so that
#: it never contradicts the data. Five-fold cross-validation on the five real data
#: sets (tiago, talos, ur10, fr3, fanuc) held out errors of 4.21, 0.78, 4.33, 1.42,
#: 0.92 mm with it; 4.19, 1.09, 4.60, 1.45, 0.87 with a tight 1 mm / 2 mrad / 20 mrad
#: prior; 4.31, 0.77, 4.43, 1.42, 0.92 with none (and talos did not converge).
DEFAULT_PRIOR = Prior()


@lru_cache(maxsize=16)  # every cost evaluation of a fit asks (a Python loop over the parameters)
def _sigmas(prior: Prior, param: Parametrisation) -> np.ndarray:
    out = np.full(param.size, np.inf)
    for t, term in enumerate(param.error_terms):
        out[param.error_slice.start + t] = prior._joint_error_sigma(term)
    for i in (i for block in param.joint_slices for i in range(block.start, block.stop)):  # the joint block only
        p = param.parameters[i]
        if p.kind == "offset":
            out[i] = prior.length if p.unit == "m" else prior.offset
        else:
            out[i] = prior.length if p.unit == "m" else prior.angle
    out.flags.writeable = False
    return out
