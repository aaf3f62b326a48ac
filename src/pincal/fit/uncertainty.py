"""How sure the calibration is: correlations, observability indices, predicted accuracy.

Observability indices (sigma: singular values of the identification
Jacobian with unit-norm columns, L identifiable parameters, m rows):
O1 = (prod sigma)^(1/L) / sqrt(m) (D-optimality), O2 = sigma_min / sigma_max
(inverse condition number), O3 = sigma_min, O4 = sigma_min^2 / sigma_max,
O5 = 1 / sum(1 / sigma). Larger is better for all five.
"""

from __future__ import annotations

import numpy as np

from pincal.records import dataclass
from pincal.measurements.scalar import unmeasured_points
from pincal.fit.result import CalibrationResult

#: Pairs of parameters whose estimates correlate more than this are named.
CORRELATION_THRESHOLD = 0.95
#: Largest Jacobian of the accuracy prediction held at once [bytes].
PREDICTION_CHUNK_BYTES = 64 * 2**20


@dataclass(frozen=True)
class ObservabilityIndices:
    """O1 to O5 of a set of singular values (see the module docstring)."""

    o1: float
    o2: float
    o3: float
    o4: float
    o5: float

    @classmethod
    def from_singular_values(cls, s: np.ndarray, n_rows: int) -> "ObservabilityIndices":
        if s.size == 0 or s[-1] <= 0:
            return cls(0.0, 0.0, 0.0, 0.0, 0.0)
        return cls(
            o1=float(np.exp(np.mean(np.log(s))) / np.sqrt(n_rows)),
            o2=float(s[-1] / s[0]),
            o3=float(s[-1]),
            o4=float(s[-1] ** 2 / s[0]),
            o5=float(1.0 / np.sum(1.0 / s)),
        )

    def as_dict(self) -> dict[str, float]:
        return {"O1": self.o1, "O2": self.o2, "O3": self.o3, "O4": self.o4, "O5": self.o5}


@dataclass(frozen=True)
class Uncertainty:
    """Uncertainty summary of a calibration.

    Attributes:
        correlations: (name, name, correlation) of parameter pairs above the threshold.
        indices: Observability indices of the identifiable parameters.
        condition_number: Of the scaled identification Jacobian.
        predicted_rms: RMS of the predicted standard deviation of the
            calibrated tool point (3D) [m] over random configurations within the
            joint ranges the data covers: the model's own uncertainty where it
            was measured (a held-out error adds the measurement's scatter and
            what the model does not hold).
        predicted_max: Largest of those over the configurations [m].
        workspace_rms: The same over the whole workspace (joint limits) [m]:
            large where the data leaves joints or regions unvisited.
        gauge: What the covariance (and so the predicted accuracy) leaves
            out because no data can see it: the overall scale when it is not
            observable (held at the nominal model's). Parameters held as
            gauge (a fixture's first placement, its turns) have no variance.
    """

    correlations: tuple[tuple[str, str, float], ...]
    indices: ObservabilityIndices
    condition_number: float
    predicted_rms: float
    predicted_max: float
    workspace_rms: float
    gauge: tuple[str, ...] = ()

    def as_dict(self) -> dict:
        return {
            "correlations_above_0.95": [{"a": a, "b": b, "correlation": c} for a, b, c in self.correlations],
            "observability": self.indices.as_dict(),
            "condition_number": self.condition_number,
            "predicted_accuracy": {
                "rms": self.predicted_rms, "max": self.predicted_max, "configurations": 500,
                "where": "within the joint ranges of the data", "gauge_excluded": list(self.gauge),
            },
            "predicted_accuracy_workspace": {"rms": self.workspace_rms, "where": "within the joint limits"},
        }


def uncertainty(result: CalibrationResult, n_configurations: int = 500, seed: int = 0) -> Uncertainty:
    """Correlations, O1-O5 and the accuracy predicted over the workspace for ``result``."""
    free = result.identifiability.identified
    names = np.array(result.param.names)[free]
    cov = result.covariance[np.ix_(free, free)]
    std = np.sqrt(np.diag(cov))
    # |corr| > threshold without forming the correlation matrix (thousands of markers: tens of MB per temporary)
    strong = np.triu(np.abs(cov) > np.outer(CORRELATION_THRESHOLD * std, std), 1)  # row-major pairs i < j
    pairs = [(str(names[i]), str(names[j]), float(cov[i, j] / (std[i] * std[j]))) for i, j in zip(*np.nonzero(strong))]
    indices = ObservabilityIndices.from_singular_values(result.identifiability.singular_values, result.n_rows)
    rng = np.random.default_rng(seed)
    per_config = _predicted_std(result, _within_data_ranges(result, n_configurations, rng))
    workspace = _predicted_std(result, result.param.robot.random_joint_positions(n_configurations, rng, margin=0.05))
    return Uncertainty(
        correlations=tuple(sorted(pairs, key=lambda p: -abs(p[2]))),
        indices=indices,
        condition_number=result.identifiability.condition_number,
        predicted_rms=float(np.sqrt(np.mean(per_config**2))),
        predicted_max=float(per_config.max()),
        workspace_rms=float(np.sqrt(np.mean(workspace**2))),
        gauge=() if result.scale_observable else ("overall scale",),
    )


def _within_data_ranges(result: CalibrationResult, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, joints) uniform random readings within each joint's range in the measured rows."""
    readings = np.concatenate([m.joint_positions for m in result.problem.measurements])
    return rng.uniform(readings.min(axis=0), readings.max(axis=0), size=(n, readings.shape[1]))


def _predicted_std(result: CalibrationResult, joint_positions: np.ndarray) -> np.ndarray:
    """(n,) predicted 3D standard deviation of the first tool point at these configurations [m]."""
    n = len(joint_positions)
    # The first point's Jacobian is (n, 3, P): configurations go in chunks of at most
    # PREDICTION_CHUNK_BYTES, so that this never needs more memory than the fit.
    per_configuration = 8 * 3 * result.param.size
    step = max(1, PREDICTION_CHUNK_BYTES // per_configuration)
    variances = []
    for start in range(0, n, step):
        chunk = joint_positions[start : start + step]
        _, jacobian = unmeasured_points(chunk, 1).linearize(result.param, result.phi)
        jacobian = jacobian.reshape(len(chunk), 3, -1)
        # Only the parameters that move the point (not the other markers'): the zero columns add nothing.
        used = np.flatnonzero(np.any(jacobian != 0.0, axis=(0, 1)))
        jacobian = jacobian[:, :, used]
        covariance = result.covariance[np.ix_(used, used)]
        variances.append(np.einsum("nip,nip->n", jacobian @ covariance, jacobian))
    return np.sqrt(np.maximum(np.concatenate(variances), 0.0))
